"""quadnmpc.logs.writer: what a run log holds, how it survives crashes, and how bad files fail."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import textwrap
from pathlib import Path
from typing import Any

import jsonschema
import mcap.opcode
import mcap.records
import numpy as np
import pytest
from mcap.reader import NonSeekingReader, SeekingReader
from mcap_protobuf.decoder import DecoderFactory

from quadnmpc.flight.closed_loop import StepRecord
from quadnmpc.codegen.model import thrust_direction
from quadnmpc.logs.writer import RunLog, part_path
from quadnmpc.logs.reader import read_run
from quadnmpc.logs.recovery import recover, recovered_path
from quadnmpc.logs.schema import STEP_SCHEMA, LogError, foxglove_schema, quaternions

DELTA = 0.05
N = 5


def record(k: int, value_function: float | None = None, lyapunov_ok: bool | None = True) -> StepRecord:
    """A deterministic synthetic step k: every field differs from step to step."""
    x = 0.1 * k + 0.01 * np.arange(8)
    x[6:] = [0.2 * math.sin(k), -0.3 * math.cos(k)]
    plan = x + 0.001 * np.arange(N + 1)[:, None]
    return StepRecord(k=k, t=k * DELTA, x=x, u=np.array([9.81 + 0.01 * k, 0.02, -0.03 * k]),
                      x_ref=np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0]),
                      value_function=100.0 / (k + 1) if value_function is None else value_function,
                      solve_time_s=1e-3 * (1 + k % 3), iterations=5 + k, status="ok" if k % 4 else "acceptable",
                      lyapunov_ok=None if k == 0 else lyapunov_ok, predicted_states=plan,
                      stage_cost=10.0 / (k + 1))


RECORDS = [record(0), record(1), record(2, value_function=math.nan, lyapunov_ok=False), record(3),
           record(4, value_function=math.inf), *(record(k) for k in range(5, 30))]
META = {"config": json.dumps({"airframe": {"yaw_deg": 30.0}}), "controller": "proposed", "backend": "c"}


def write_log(path: Path, records: list[StepRecord] = RECORDS, meta: dict[str, str] = META) -> Path:
    with RunLog(path, meta) as log:
        for r in records:
            log.write_step(r)
        return log.finish({"converged": "true"})


def assert_same_step(got: dict, rec: StepRecord) -> None:
    assert got["k"] == rec.k and got["t"] == rec.t
    for key in ("x", "u", "x_ref"):
        np.testing.assert_array_equal(got[key], getattr(rec, key))
    if math.isfinite(rec.value_function):
        assert got["value_function"] == rec.value_function
    else:  # written as null, read back as NaN
        assert math.isnan(got["value_function"])
    assert got["solve_time_s"] == rec.solve_time_s and got["iterations"] == rec.iterations
    assert got["stage_cost"] == rec.stage_cost
    assert got["status"] == rec.status and got["lyapunov_ok"] is rec.lyapunov_ok
    np.testing.assert_array_equal(got["predicted_positions"], rec.predicted_states[:, :3])


def test_round_trip_gives_every_field_back(tmp_path):
    path = write_log(tmp_path / "run.mcap")
    data = read_run(path)
    assert len(data.steps) == len(RECORDS)
    for got, rec in zip(data.steps, RECORDS):
        assert_same_step(got, rec)
    assert data.run == META
    assert data.result == {"steps": str(len(RECORDS)), "converged": "true", "status": "finished"}
    assert data.array("x").shape == (len(RECORDS), 8)


def test_non_finite_is_null_and_the_jsonschema_validates_every_step(tmp_path):
    x = RECORDS[3].x.copy()
    x[2] = -math.inf
    bad = StepRecord(**{**RECORDS[3].__dict__, "k": 30, "t": 30 * DELTA, "x": x})
    path = write_log(tmp_path / "run.mcap", [*RECORDS, bad])
    with open(path, "rb") as f:
        messages = [(s, c, json.loads(m.data, parse_constant=pytest.fail))  # NaN/Infinity are not JSON
                    for s, c, m in SeekingReader(f).iter_messages(topics=["/control/step"])]
    assert len(messages) == len(RECORDS) + 1
    schema, channel, _ = messages[0]
    assert schema.encoding == "jsonschema" and channel.message_encoding == "json"
    in_file = json.loads(schema.data)
    assert in_file == foxglove_schema(STEP_SCHEMA)
    exact, foxglove = jsonschema.Draft202012Validator(STEP_SCHEMA), jsonschema.Draft202012Validator(in_file)
    for _, _, msg in messages:
        exact.validate(msg)
        if None not in (msg["value_function"], msg["lyapunov_ok"], msg["decrease_ratio"], *msg["x"]):  # null is documented, not typed
            foxglove.validate(msg)
    assert messages[2][2]["value_function"] is None and messages[4][2]["value_function"] is None
    assert messages[-1][2]["x"][2] is None and math.isnan(read_run(path).steps[-1]["x"][2])
    with pytest.raises(jsonschema.ValidationError):
        exact.validate({**messages[1][2], "x": [0.0] * 7})


FOXGLOVE_FIELD_TYPES = {"boolean", "string", "number", "integer", "object", "array"}


def assert_foxglove_parses(schema: dict) -> None:
    """The rules of Foxglove's parseJsonSchema (packages/mcap-support): an object whose every
    property has one supported type, arrays with items of one supported type."""
    assert schema["type"] == "object"
    for name, field in schema["properties"].items():
        assert isinstance(field.get("type"), str) and field["type"] in FOXGLOVE_FIELD_TYPES, name
        if field["type"] == "object":
            assert_foxglove_parses(field)
        if field["type"] == "array":
            item = field["items"].get("type")
            assert isinstance(item, str) and item in FOXGLOVE_FIELD_TYPES - {"array"}, name


def test_the_schema_in_the_file_is_one_foxglove_parses():
    assert_foxglove_parses(foxglove_schema(STEP_SCHEMA))
    with pytest.raises(AssertionError):
        assert_foxglove_parses(STEP_SCHEMA)  # ["number", "null"] is what Foxglove rejects


def rotation(phi: float, theta: float, psi: float) -> np.ndarray:
    c, s = np.cos, np.sin
    Rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    Ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    Rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def matrix(q) -> np.ndarray:
    x, y, z, w = q.x, q.y, q.z, q.w
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_tf_and_horizon_decode_as_foxglove_messages(tmp_path):
    path = write_log(tmp_path / "run.mcap")
    yaw = math.radians(30.0)
    with open(path, "rb") as f:
        decoded = list(SeekingReader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(
            topics=["/tf", "/horizon"]))
    tfs = [d for d in decoded if d.channel.topic == "/tf"]
    horizons = [d for d in decoded if d.channel.topic == "/horizon"]
    assert len(tfs) == len(horizons) == len(RECORDS)
    for tf, hz, rec in zip(tfs, horizons, RECORDS):
        assert tf.schema.name == "foxglove.FrameTransform" and hz.schema.name == "foxglove.PosesInFrame"
        t_ns = round(rec.t * 1e9)
        assert tf.message.log_time == tf.message.publish_time == t_ns == hz.message.log_time
        m = tf.decoded_message
        assert (m.parent_frame_id, m.child_frame_id) == ("world", "base_link")
        assert m.timestamp.ToNanoseconds() == t_ns
        np.testing.assert_array_equal([m.translation.x, m.translation.y, m.translation.z], rec.x[:3])
        R = matrix(m.rotation)
        np.testing.assert_allclose(R, rotation(rec.x[6], rec.x[7], yaw), atol=1e-12)
        np.testing.assert_allclose(R[:, 2], thrust_direction(rec.x[6], rec.x[7], yaw).full().ravel(), atol=1e-12)
        h = hz.decoded_message
        assert h.frame_id == "world" and len(h.poses) == N + 1
        for pose, state in zip(h.poses, rec.predicted_states):
            assert [pose.position.x, pose.position.y, pose.position.z] == list(state[:3])
            np.testing.assert_allclose(matrix(pose.orientation), rotation(state[6], state[7], yaw), atol=1e-12)


def test_quaternions_are_unit_and_yaw_defaults_to_zero(tmp_path):
    q = quaternions(np.array([0.3, -1.0]), np.array([0.5, 2.0]), 1.2)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0)
    path = write_log(tmp_path / "run.mcap", RECORDS[:3], {"controller": "proposed"})
    with open(path, "rb") as f:
        tf = next(SeekingReader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages(topics=["/tf"]))
    np.testing.assert_allclose(matrix(tf.decoded_message.rotation), rotation(*RECORDS[0].x[6:], 0.0), atol=1e-12)


def test_the_part_file_is_renamed_on_finish(tmp_path):
    path = tmp_path / "logs" / "deep" / "run.mcap"
    with RunLog(path, META) as log:
        log.write_step(RECORDS[0])
        assert part_path(path).exists() and not path.exists()
        assert log.finish({}) == path
    assert path.exists() and not part_path(path).exists()
    # The file is whole: a reader that checks every CRC, data section included, reads it to the end.
    with open(path, "rb") as f:
        assert len(list(NonSeekingReader(f, validate_crcs=True).iter_messages())) == 3


def test_an_exception_inside_with_leaves_a_readable_part(tmp_path):
    path = tmp_path / "run.mcap"
    with pytest.raises(RuntimeError, match="boom"):
        with RunLog(path, META) as log:
            for r in RECORDS[:7]:
                log.write_step(r)
            raise RuntimeError("boom")
    assert not path.exists()
    data = read_run(part_path(path))
    assert [s["k"] for s in data.steps] == list(range(7))
    assert data.result == {"steps": "7", "status": "interrupted", "reason": "RuntimeError"}


def test_ctrl_c_inside_the_writer_keeps_the_steps_up_to_the_last_flush(tmp_path, monkeypatch):
    """Ctrl-C after half a message record of step 25 is in the open chunk: the file must not seal it."""
    real_write = mcap.records.Message.write

    def half_write(message: mcap.records.Message, stream: Any) -> None:
        if message.log_time == round(RECORDS[25].t * 1e9):
            stream.start_record(mcap.opcode.Opcode.MESSAGE)
            stream.write2(message.channel_id)
            raise KeyboardInterrupt
        real_write(message, stream)

    monkeypatch.setattr(mcap.records.Message, "write", half_write)
    path = tmp_path / "run.mcap"
    with pytest.raises(KeyboardInterrupt):
        with RunLog(path, META) as log:
            for r in RECORDS:
                log.write_step(r)
    data = read_run(part_path(path))
    assert [s["k"] for s in data.steps] == list(range(21))  # flushed at t = 0 and 1 s (step 20)
    assert data.result["status"] == "interrupted" and data.result["reason"] == "KeyboardInterrupt"
    assert data.run == META and not list(tmp_path.glob("*.recovering"))


def test_a_failed_rename_is_a_log_error_and_keeps_the_part(tmp_path):
    path = tmp_path / "run.mcap"
    with RunLog(path, META) as log:
        log.write_step(RECORDS[0])
        (path / "in the way").mkdir(parents=True)  # a folder took the log's name meanwhile
        with pytest.raises(LogError, match="cannot rename"):
            log.finish({})
    assert read_run(part_path(path)).result["status"] == "finished"


def test_leaving_with_without_finish_finishes(tmp_path):
    path = tmp_path / "run.mcap"
    with RunLog(path, META) as log:
        log.write_step(RECORDS[0])
    assert read_run(path).result["status"] == "finished"


@pytest.mark.parametrize("where", ["parent is a file", "grandparent is a file", "path is a folder"])
def test_an_unwritable_path_raises_log_error_and_leaves_nothing(tmp_path, where):
    (tmp_path / "file").write_text("x")
    (tmp_path / "folder").mkdir()
    path = {"parent is a file": tmp_path / "file" / "run.mcap",
            "grandparent is a file": tmp_path / "file" / "a" / "b" / "run.mcap",
            "path is a folder": tmp_path / "folder"}[where]
    with pytest.raises(LogError) as e:
        RunLog(path, META)
    assert "\n" not in str(e.value) and str(path) in str(e.value)
    assert sorted(p.name for p in tmp_path.rglob("*")) == ["file", "folder"]


def test_metadata_must_be_strings(tmp_path):
    with pytest.raises(TypeError):
        RunLog(tmp_path / "run.mcap", {"steps": 3})  # type: ignore[dict-item]
    assert list(tmp_path.iterdir()) == []


WRITER = textwrap.dedent("""
    import signal, sys, time
    from pathlib import Path
    # Python leaves SIGINT ignored when it starts with it ignored (a background job of a shell
    # without job control): the interrupt test must not depend on how pytest was started
    signal.signal(signal.SIGINT, signal.default_int_handler)
    sys.path.insert(0, {tests!r})
    from test_mcap_log import META, record
    from quadnmpc.logs.writer import RunLog
    with RunLog(Path({path!r}), META) as log:
        for k in range({steps}):
            log.write_step(record(k))
        print("written", flush=True)
        time.sleep(60)
""")


def start_writer(path: Path, steps: int) -> subprocess.Popen:
    code = WRITER.format(tests=str(Path(__file__).parent), path=str(path), steps=steps)
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
    assert p.stdout is not None and p.stdout.readline().strip() == "written"
    return p


def test_a_killed_writer_leaves_a_file_that_recover_salvages(tmp_path):
    path = tmp_path / "run.mcap"
    steps = 60  # t = 0 .. 2.95 s: flushed at t = 0, 1 and 2 s; the last 19 steps are in memory
    p = start_writer(path, steps)
    p.send_signal(signal.SIGKILL)
    p.wait(10)
    part = part_path(path)
    assert not path.exists() and part.exists()
    with pytest.raises(LogError, match="recover"):
        read_run(part)
    dst, n = recover(part)
    assert dst == tmp_path / "run-recovered.mcap" and part.exists()
    flushed = round(2.0 / DELTA) + 1
    assert flushed <= n <= steps
    data = read_run(dst)
    for got, k in zip(data.steps, range(n), strict=True):
        assert_same_step(got, record(k))
    assert data.run == META and data.result["status"] == "recovered" and data.result["steps"] == str(n)
    with open(dst, "rb") as f:
        assert len(list(NonSeekingReader(f, validate_crcs=True).iter_messages())) == 3 * n


def test_sigint_closes_the_log_as_an_interrupted_part(tmp_path):
    path = tmp_path / "run.mcap"
    p = start_writer(path, 45)
    p.send_signal(signal.SIGINT)
    p.wait(10)
    assert p.returncode != 0
    data = read_run(part_path(path))
    assert len(data.steps) == 45 and data.result["status"] == "interrupted"
    assert data.result["reason"] == "KeyboardInterrupt"


def test_at_most_one_simulated_second_is_lost_at_any_time(tmp_path):
    """After every step, what is on disk already holds every step but those of the last second."""
    path = tmp_path / "run.mcap"
    snapshot = tmp_path / "snapshot.mcap.part"
    with RunLog(path, META) as log:
        for k in range(50):
            log.write_step(record(k))
            snapshot.write_bytes(part_path(path).read_bytes())
            _, n = recover(snapshot, tmp_path / "snapshot.mcap")
            assert n >= 1 and (k + 1 - n) * DELTA < 1.0, (k, n)
        log.finish({})


def test_recover_of_any_truncation_is_a_prefix_of_the_run(tmp_path):
    data = write_log(tmp_path / "run.mcap").read_bytes()
    cut = tmp_path / "cut.mcap.part"
    counts = []
    for size in np.linspace(200, len(data), 40).astype(int):
        cut.write_bytes(data[:size])
        dst, n = recover(cut)
        steps = read_run(dst).steps
        assert len(steps) == n
        for got, rec in zip(steps, RECORDS):
            assert_same_step(got, rec)
        counts.append(n)
    assert counts == sorted(counts) and counts[-1] == len(RECORDS)


def test_recover_of_a_whole_file_keeps_its_result(tmp_path):
    dst, n = recover(write_log(tmp_path / "run.mcap"), tmp_path / "copy.mcap")
    assert n == len(RECORDS) and read_run(dst).result["status"] == "finished"


def test_recover_never_overwrites_its_source(tmp_path):
    src = write_log(tmp_path / "run.mcap")
    before = src.read_bytes()
    with pytest.raises(LogError, match="never overwrites"):
        recover(src, src)
    assert src.read_bytes() == before


def test_recover_may_write_the_final_name_of_a_part(tmp_path):
    part = part_path(tmp_path / "run.mcap")
    part.write_bytes(write_log(tmp_path / "x.mcap").read_bytes()[:-500])
    dst, n = recover(part, tmp_path / "run.mcap")
    assert dst == tmp_path / "run.mcap" and part.exists() and len(read_run(dst).steps) == n


def test_recovered_path():
    assert recovered_path(Path("logs/a.mcap.part")) == Path("logs/a-recovered.mcap")
    assert recovered_path(Path("logs/a.mcap")) == Path("logs/a-recovered.mcap")


def corrupted(tmp_path: Path) -> dict[str, Path]:
    good = write_log(tmp_path / "good.mcap").read_bytes()
    flipped = bytearray(good)
    flipped[len(good) // 2] ^= 0xFF  # inside a compressed chunk
    files = {"random bytes": np.random.default_rng(1).bytes(5000), "empty": b"", "truncated header": good[:12],
             "flipped byte": bytes(flipped), "text": b"hello\n"}
    out = {}
    for name, content in files.items():
        out[name] = tmp_path / f"{name.replace(' ', '_')}.mcap"
        out[name].write_bytes(content)
    return out


def test_corrupted_files_raise_a_one_line_log_error(tmp_path):
    for name, path in corrupted(tmp_path).items():
        with pytest.raises(LogError) as e:
            read_run(path)
        assert "\n" not in str(e.value) and str(path) in str(e.value), name
    with pytest.raises(LogError, match="no such file|No such file"):
        read_run(tmp_path / "missing.mcap")


def test_recover_refuses_what_is_not_mcap(tmp_path):
    files = corrupted(tmp_path)
    for name in ("random bytes", "empty", "text"):
        with pytest.raises(LogError, match="not an MCAP file"):
            recover(files[name])
    assert not list(tmp_path.glob("*-recovered.mcap"))


def damaged_copies(good: bytes, count: int) -> list[bytes]:
    """Seeded, uniform damage: 1 to 3 flipped bytes, a cut, or both."""
    rng = np.random.default_rng(7)
    out = []
    for i in range(count):
        bad = bytearray(good)
        if i % 3 != 1:
            for at in rng.integers(0, len(good), rng.integers(1, 4)):
                bad[at] ^= int(rng.integers(1, 256))
        if i % 3 != 0:
            bad = bad[: rng.integers(0, len(good))]
        out.append(bytes(bad))
    return out


def test_damage_anywhere_is_a_log_error_or_the_true_steps(tmp_path):
    """Flip bytes or cut the file anywhere: reading never gives wrong steps nor another exception,
    and recovering gives a prefix of the true steps."""
    good = write_log(tmp_path / "run.mcap", RECORDS[:12]).read_bytes()
    path = tmp_path / "bad.mcap"
    outcomes = {"read": 0, "refused": 0, "salvaged": 0}
    for bad in damaged_copies(good, 300):
        path.write_bytes(bad)
        try:
            steps = read_run(path).steps
            outcomes["read"] += 1
            assert len(steps) == 12
            for got, rec in zip(steps, RECORDS):
                assert_same_step(got, rec)
        except LogError as e:
            assert "\n" not in str(e)
        try:
            dst, n = recover(path)
        except LogError:
            outcomes["refused"] += 1
            continue
        outcomes["salvaged"] += n > 0
        salvaged = read_run(dst).steps
        assert len(salvaged) == n
        for got, rec in zip(salvaged, RECORDS):
            assert_same_step(got, rec)
    assert min(outcomes.values()) > 0, outcomes  # the damage reached every case
