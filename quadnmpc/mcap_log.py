"""Every closed-loop run as one MCAP file that Foxglove opens. The only module that imports mcap.

Channels (log time = publish time = simulated time):
  /control/step  JSON with a jsonschema: the step record of the closed loop, one message per step k
  /tf            foxglove.FrameTransform world -> base_link: the vehicle's pose
  /horizon       foxglove.PosesInFrame in world: the predicted positions X_0..X_N
  /hil/link      JSON (HIL runs only, `quadnmpc hil`): the link's record of step k (round trip, miss, losses)
Metadata records: `run` (config, certificate, versions; written at open) and `result` (at close).

Crash safety: the file is written as `<path>.part`; the open chunk is ended, flushed and fsynced at the
first step and then once per simulated second, so a killed process loses at most the last second.
`finish` closes the file and renames it; an exception inside `with` closes it as an interrupted
`.part`; `recover` salvages the intact prefix of a file whose writer was killed.
"""
from __future__ import annotations

import json
import math
import os
import struct
import subprocess
from contextlib import suppress
from dataclasses import dataclass, field
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, BinaryIO

import numpy as np
import zstandard
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer
from mcap_protobuf.schema import register_schema

from .codegen.config import NU, NX, REPO

if TYPE_CHECKING:
    from .closed_loop import RunResult, StepRecord
    from .codegen.certificate import Certificate
    from .codegen.config import Config

STEP_TOPIC, TF_TOPIC, HORIZON_TOPIC, HIL_TOPIC = "/control/step", "/tf", "/horizon", "/hil/link"
HIL_SCHEMA_NAME = "quadnmpc.HilLink"
WORLD_FRAME, BODY_FRAME = "world", "base_link"
STEP_SCHEMA_NAME = "quadnmpc.ControlStep"
FLUSH_EVERY_S = 1.0  # simulated seconds between durable flushes (issue 4: at least once a second)
PART = ".part"
LIBRARY = f"quadnmpc {LIBRARY_IDENTIFIER}"


class LogError(OSError, ValueError):
    """A log that cannot be written or read; the message is one line. An OSError because it is about
    a file, a ValueError because the CLI prints quadnmpc's ValueErrors as one line and exits 2."""


def _floats(n: int) -> dict[str, Any]:
    return {"type": "array", "items": {"type": ["number", "null"]}, "minItems": n, "maxItems": n}


# Non-finite floats (V_N of a failed solve is NaN) are written as null: JSON has no NaN. This is the
# exact schema of a message; the file carries foxglove_schema(STEP_SCHEMA).
STEP_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": STEP_SCHEMA_NAME,
    "description": "One MPC step k of a quadnmpc closed-loop run; a null number is a non-finite one",
    "type": "object",
    "properties": {
        "k": {"type": "integer", "minimum": 0, "description": "MPC step"},
        "t": {"type": "number", "description": "simulated time, s"},
        "x": {**_floats(NX), "description": "state measured before the solve: p (m), v (m/s), phi, theta (rad)"},
        "u": {**_floats(NU), "description": "input applied: thrust (m/s^2), roll and pitch commands (rad)"},
        "x_ref": {**_floats(NX), "description": "reference state at this step"},
        "value_function": {"type": ["number", "null"], "description": "V_N(x_k); null when not finite"},
        "stage_cost": {"type": ["number", "null"], "description": "l(x_k, u_k) of the controller's OCP, for (9)"},
        "solve_time_s": {"type": ["number", "null"], "description": "wall time of the controller call, s"},
        "iterations": {"type": "integer", "minimum": 0, "description": "Ipopt iterations"},
        "status": {"type": "string", "description": "controller status"},
        "consecutive_fallbacks": {"type": "integer", "minimum": 0,
                                  "description": "calls in a row, this one included, that applied a fallback input"},
        "lyapunov_ok": {"type": ["boolean", "null"], "description": "(9) held from the previous step; null at k = 0"},
        "decrease_ratio": {"type": ["number", "null"],
                           "description": "(V_N(x_{k-1}) - V_N(x_k)) / l(x_{k-1}, u_{k-1}), the controller's "
                                          "monitor of (9) (the C runtime's qn_stats); null when undefined"},
        "decrease_ok": {"type": "boolean", "description": "decrease_ratio >= the certificate's alpha_N"},
    },
    "required": ["k", "t", "x", "u", "x_ref", "value_function", "stage_cost", "solve_time_s", "iterations",
                 "status", "consecutive_fallbacks", "lyapunov_ok", "decrease_ratio", "decrease_ok"],
    "additionalProperties": False,
}
STEP_FLOAT_ARRAYS = ("x", "u", "x_ref")
STEP_FLOATS = ("t", "value_function", "stage_cost", "solve_time_s", "decrease_ratio")

_count = {"type": "integer", "minimum": 0}
HIL_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": HIL_SCHEMA_NAME,
    "description": "The HIL link at MPC step k (quadnmpc/hil_link.py); a null number is a non-finite one",
    "type": "object",
    "properties": {
        "k": {**_count, "description": "MPC step"},
        "t": {"type": "number", "description": "simulated time, s"},
        "seq": {**_count, "description": "sequence number of the step's request"},
        "attempts": {**_count, "description": "transmissions of the request (lockstep retransmits a lost one)"},
        "replied": {"type": "boolean", "description": "the step's reply arrived (else the last input received was applied)"},
        "rtt_s": {"type": ["number", "null"], "description": "wall time from the first transmission to the reply, s; null without one"},
        "deadline_miss": {"type": "boolean", "description": "no reply within delta of the request"},
        "lost": {**_count, "description": "datagrams the link dropped during this step, both ways"},
        "late_replies": {**_count, "description": "replies to earlier steps that arrived during this step"},
        "malformed_replies": {**_count, "description": "datagrams from the node that were no reply, so far"},
        "node_malformed": {"type": ["integer", "null"], "minimum": 0,
                           "description": "requests the node dropped or found non-finite, so far (its last reply)"},
        "node_skipped": {"type": ["integer", "null"], "minimum": 0,
                         "description": "requests the node skipped for a newer one while busy, so far (its last reply)"},
        "node_status": {"type": ["string", "null"], "description": "the node's qn_solve status; null without a reply"},
        "node_solve_time_s": {"type": ["number", "null"], "description": "the node's qn_solve wall time, s"},
    },
    "required": ["k", "t", "seq", "attempts", "replied", "rtt_s", "deadline_miss", "lost", "late_replies",
                 "malformed_replies", "node_malformed", "node_skipped", "node_status", "node_solve_time_s"],
    "additionalProperties": False,
}
HIL_FLOATS = ("t", "rtt_s", "node_solve_time_s")


def foxglove_schema(schema: Any) -> Any:
    """The schema with one type per field, the form Foxglove parses: it rejects a field typed
    ["number", "null"]. The file carries this one, so its nulls are documented, not typed."""
    if isinstance(schema, list):
        return [foxglove_schema(s) for s in schema]
    if not isinstance(schema, dict):
        return schema
    out = {k: foxglove_schema(v) for k, v in schema.items()}
    if isinstance(out.get("type"), list):
        out["type"] = next(t for t in out["type"] if t != "null")
    return out


# ---- encoding ---------------------------------------------------------------------------------

def jsonable(v: Any) -> Any:
    """v with numpy values as Python ones and non-finite floats as None, so json.dumps gives JSON."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [jsonable(x) for x in v]
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return float(v) if math.isfinite(v) else None
    return v


def dumps(v: Any) -> str:
    return json.dumps(jsonable(v), separators=(",", ":"), allow_nan=False)


def _ns(t: float) -> int:
    return round(t * 1e9)


def _finite(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_list(a: np.ndarray) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in np.asarray(a, float).tolist()]


def step_json(rec: StepRecord) -> dict[str, Any]:
    """The /control/step message of one step, as a JSON-ready dict."""
    return {
        "k": int(rec.k), "t": float(rec.t), "x": _finite_list(rec.x), "u": _finite_list(rec.u),
        "x_ref": _finite_list(rec.x_ref), "value_function": _finite(rec.value_function),
        "stage_cost": _finite(rec.stage_cost),
        "solve_time_s": _finite(rec.solve_time_s), "iterations": int(rec.iterations), "status": str(rec.status),
        "consecutive_fallbacks": int(rec.consecutive_fallbacks),
        "lyapunov_ok": None if rec.lyapunov_ok is None else bool(rec.lyapunov_ok),
        "decrease_ratio": _finite(rec.decrease_ratio), "decrease_ok": bool(rec.decrease_ok),
    }


def quaternions(phi: np.ndarray, theta: np.ndarray, psi: float) -> np.ndarray:
    """(..., 4) quaternions (x, y, z, w) of R = Rz(psi) Ry(theta) Rx(phi), the attitude of model (10)."""
    cr, sr = np.cos(phi / 2), np.sin(phi / 2)
    cp, sp = np.cos(theta / 2), np.sin(theta / 2)
    cy, sy = math.cos(psi / 2), math.sin(psi / 2)
    return np.stack([sr * cp * cy - cr * sp * sy,
                     cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy,
                     cr * cp * cy + sr * sp * sy], axis=-1)


def tf_message(rec: StepRecord, yaw: float) -> FrameTransform:
    m = FrameTransform(parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME)
    m.timestamp.FromNanoseconds(_ns(rec.t))
    x = np.asarray(rec.x, float).tolist()
    m.translation.x, m.translation.y, m.translation.z = x[0:3]
    q = m.rotation
    q.x, q.y, q.z, q.w = quaternions(np.float64(x[6]), np.float64(x[7]), yaw).tolist()
    return m


def horizon_message(rec: StepRecord, yaw: float) -> PosesInFrame:
    m = PosesInFrame(frame_id=WORLD_FRAME)
    m.timestamp.FromNanoseconds(_ns(rec.t))
    states = np.asarray(rec.predicted_states, float).reshape(-1, NX)
    rotations = quaternions(states[:, 6], states[:, 7], yaw).tolist()
    for p, q in zip(states[:, :3].tolist(), rotations):
        pose = m.poses.add()
        pose.position.x, pose.position.y, pose.position.z = p
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    return m


# ---- metadata ---------------------------------------------------------------------------------

def git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "HEAD"], capture_output=True, text=True,
                             timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return out.stdout.strip() if out.returncode == 0 and out.stdout.strip() else "unknown"


def run_metadata(cfg: Config, certificate: Certificate, controller: str, backend: str, plant: dict[str, Any],
                 extra: dict[str, Any]) -> dict[str, str]:
    """The `run` record: what is needed to reproduce the run. `extra` (ipopt_version, start, ...) is
    added last and wins; values that are not strings are stored as JSON."""
    import casadi  # here, not at the top: reading logs must not pay for importing CasADi

    meta = {
        "config": dumps(cfg.as_dict()), "certificate": dumps(certificate.as_json()),
        "controller": controller, "backend": backend, "plant": dumps(plant),
        "tolerance": repr(cfg.scenario.tolerance), "git_commit": git_commit(),
        "casadi_version": casadi.__version__,
    }
    meta.update({k: v if isinstance(v, str) else dumps(v) for k, v in extra.items()})
    return meta


def result_metadata(result: RunResult) -> dict[str, str]:
    """The `result` record of a finished run: steps, converged, x_final (JSON)."""
    return {"steps": str(len(result.records)), "converged": dumps(result.converged),
            "x_final": dumps(result.x_final)}


def _yaw(metadata: dict[str, str]) -> float:
    """psi from the config in the run record (held constant by the model), else 0."""
    try:
        return math.radians(float(json.loads(metadata["config"])["airframe"]["yaw_deg"]))
    except (KeyError, TypeError, ValueError):
        return 0.0


def _check_strings(metadata: dict[str, str]) -> None:
    bad = [k for k, v in metadata.items() if not (isinstance(k, str) and isinstance(v, str))]
    if bad:
        raise TypeError(f"MCAP metadata must map str to str; not so for {bad}")


# ---- writing ----------------------------------------------------------------------------------

def part_path(path: Path) -> Path:
    return path.with_name(path.name + PART)


def _open_for_writing(path: Path) -> BinaryIO:
    """Open `path` for writing, creating its folders; on failure leave nothing behind."""
    created = [d for d in (path.parent, *path.parent.parents) if not d.exists()]
    blocker = next(d for d in (path.parent, *path.parent.parents) if d.exists())
    if not blocker.is_dir():
        raise LogError(f"cannot write {path}: {blocker} is a file, not a folder")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        return open(path, "wb")
    except OSError as e:
        for d in created:  # deepest first
            with suppress(OSError):
                d.rmdir()
        raise LogError(f"cannot write {path}: {e.strerror or e}") from None


class _McapFile:
    """An MCAP writer on a file we own, with durable flushes."""

    def __init__(self, path: Path) -> None:
        self.file = _open_for_writing(path)
        self.writer = Writer(self.file, compression=CompressionType.ZSTD, enable_data_crcs=True)
        self.writer.start(library=LIBRARY)

    def durable_flush(self) -> None:
        self.writer.flush()  # ends the open chunk and writes it out
        os.fsync(self.file.fileno())

    def close(self) -> None:
        try:
            self.writer.finish()
            self.file.flush()
            os.fsync(self.file.fileno())
        finally:
            self.file.close()


class RunLog:
    """The MCAP log of one run, a StepSink of the closed loop. Use it as a context manager and call
    `finish(result)` at the end; see the module docstring for what survives a crash."""

    def __init__(self, path: str | Path, metadata: dict[str, str], flush_every_s: float = FLUSH_EVERY_S) -> None:
        _check_strings(metadata)
        self.path = Path(path)
        self.part = part_path(self.path)
        if self.path.is_dir():
            raise LogError(f"cannot write {self.path}: is a directory")
        self._yaw = _yaw(metadata)
        self._flush_every_ns = _ns(flush_every_s)
        self._last_flush_ns: int | None = None
        self.steps = 0
        self._closed = False
        self._writing = False  # inside the writer: an exception now may leave half a record in memory
        self._out = _McapFile(self.part)
        w = self._out.writer
        w.add_metadata("run", metadata)
        step_schema = w.register_schema(STEP_SCHEMA_NAME, SchemaEncoding.JSONSchema,
                                        json.dumps(foxglove_schema(STEP_SCHEMA)).encode())
        self._step = w.register_channel(STEP_TOPIC, MessageEncoding.JSON, step_schema)
        self._tf = w.register_channel(TF_TOPIC, MessageEncoding.Protobuf, register_schema(w, FrameTransform))
        self._horizon = w.register_channel(HORIZON_TOPIC, MessageEncoding.Protobuf, register_schema(w, PosesInFrame))
        self._link: int | None = None  # the /hil/link channel, registered by its first record
        self._out.file.flush()  # the header and the run record are on disk before the first step

    def write_link(self, t: float, record: dict[str, Any]) -> None:
        """One /hil/link record (HIL_SCHEMA) at simulated time t; write it after its step."""
        w = self._out.writer
        if self._link is None:
            schema = w.register_schema(HIL_SCHEMA_NAME, SchemaEncoding.JSONSchema,
                                       json.dumps(foxglove_schema(HIL_SCHEMA)).encode())
            self._link = w.register_channel(HIL_TOPIC, MessageEncoding.JSON, schema)
        w.add_message(self._link, _ns(t), dumps({**record, "t": t}).encode(), _ns(t))

    def write_step(self, rec: StepRecord) -> None:
        t = _ns(rec.t)
        tf = tf_message(rec, self._yaw).SerializeToString()
        horizon = horizon_message(rec, self._yaw).SerializeToString()
        step = json.dumps(step_json(rec), separators=(",", ":"), allow_nan=False).encode()
        w = self._out.writer
        self._writing = True
        # /control/step last: a step counted on it has its /tf and /horizon in this or an earlier chunk.
        w.add_message(self._tf, t, tf, t)
        w.add_message(self._horizon, t, horizon, t)
        w.add_message(self._step, t, step, t)
        self.steps += 1
        if self._last_flush_ns is None or t - self._last_flush_ns >= self._flush_every_ns:
            self._out.durable_flush()
            self._last_flush_ns = t
        self._writing = False

    def _close(self, result: dict[str, str]) -> None:
        self._closed = True
        self._out.writer.add_metadata("result", {"steps": str(self.steps), **result})
        self._out.close()

    def finish(self, result: dict[str, str]) -> Path:
        """Write the `result` record, close, and rename `<path>.part` to `<path>`."""
        if self._closed:
            raise ValueError(f"{self.part}: log already closed")
        _check_strings(result)
        self._close({**result, "status": "finished"})
        try:
            os.replace(self.part, self.path)
        except OSError as e:
            raise LogError(f"cannot rename {self.part} to {self.path}: {e.strerror or e}") from None
        return self.path

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._closed:
            return
        if exc_type is None:
            self.finish({})
            return
        # Keep the run as a complete `.part`; a failure to close must not hide the original exception.
        with suppress(OSError):
            if self._writing:
                self._salvage(exc_type.__name__)
            else:
                self._close({"status": "interrupted", "reason": exc_type.__name__})

    def _salvage(self, reason: str) -> None:
        """Interrupted inside the writer (Ctrl-C lands anywhere): sealing the open chunk could seal
        half a record, so keep what the file holds, the steps up to the last flush."""
        self._closed = True
        self._out.file.close()  # unfinished: only whole records were written to it
        scan = _scan(self.part)
        steps = len(scan.topic_messages(STEP_TOPIC))
        _write_copy(scan, self.part, {"status": "interrupted", "reason": reason, "steps": str(steps),
                                      "kept": "the steps up to the last flush"})


# ---- reading ----------------------------------------------------------------------------------

@dataclass
class _Scan:
    """The records of a file read in order up to its end or to the first damage."""
    header: bool = False
    complete: bool = False  # the footer and the closing magic were read
    damage: str | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)

    def add(self, record: Any) -> None:
        # The first definition wins: the summary's copies of schemas and channels have no CRC.
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            self.messages.append(record)
        elif isinstance(record, Metadata):
            self.metadata.append(record)

    def topic_messages(self, topic: str) -> list[Message]:
        ids = {c.id for c in self.channels.values() if c.topic == topic}
        return [m for m in self.messages if m.channel_id in ids]


# What damage looks like to the reader: short reads, bad lengths, bad CRCs, undecodable chunks.
DAMAGE = (McapError, ValueError, struct.error, zstandard.ZstdError)


def _describe(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


def _scan(path: Path) -> _Scan:
    """Read records in order; a chunk counts only if its CRC checks, and the whole data section is
    checked against the CRC at its end."""
    scan = _Scan()
    try:
        f = open(path, "rb")
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    with f:
        size = os.fstat(f.fileno()).st_size
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=size)
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    scan.header = True
                elif isinstance(record, Chunk):
                    for r in breakup_chunk(record, validate_crc=True):
                        scan.add(r)
                else:
                    scan.add(record)
            scan.complete = True  # the reader stops only after the footer and the closing magic
        except DAMAGE as e:
            scan.damage = _describe(e)
    return scan


@dataclass(frozen=True)
class RunData:
    """A run read back from its log: metadata records by name, and one dict per step."""
    path: Path
    metadata: dict[str, dict[str, str]]
    steps: list[dict[str, Any]]
    links: list[dict[str, Any]] = field(default_factory=list)  # /hil/link, HIL runs only

    @property
    def run(self) -> dict[str, str]:
        return self.metadata.get("run", {})

    @property
    def result(self) -> dict[str, str] | None:
        return self.metadata.get("result")

    def array(self, key: str) -> np.ndarray:
        """One step field stacked over the steps, e.g. array("x") is (K, 8)."""
        return np.array([s[key] for s in self.steps], float)


def _step_from_json(data: bytes, positions: np.ndarray) -> dict[str, Any]:
    d = json.loads(data)
    for key in STEP_FLOAT_ARRAYS:
        d[key] = np.array([np.nan if v is None else v for v in d[key]], float)
    for key in STEP_FLOATS:  # .get: logs written before stage_cost was logged read it as NaN
        d[key] = np.nan if d.get(key) is None else float(d[key])
    d.setdefault("consecutive_fallbacks", 0)  # logs written before it was logged
    d.setdefault("decrease_ok", False)
    d["predicted_positions"] = positions
    return d


def _positions(data: bytes) -> np.ndarray:
    poses = PosesInFrame.FromString(data).poses
    return np.array([[p.position.x, p.position.y, p.position.z] for p in poses], float).reshape(-1, 3)


def _run_data(path: Path, scan: _Scan) -> RunData:
    metadata = {m.name: dict(m.metadata) for m in scan.metadata}
    if "run" not in metadata:
        raise LogError(f"{path}: not a quadnmpc run log (no `run` metadata record)")
    horizons = {m.log_time: m.data for m in scan.topic_messages(HORIZON_TOPIC)}
    empty = np.zeros((0, 3))
    try:
        steps = [_step_from_json(m.data, _positions(horizons[m.log_time]) if m.log_time in horizons else empty)
                 for m in scan.topic_messages(STEP_TOPIC)]
    except (ValueError, KeyError, TypeError, DecodeError) as e:
        raise LogError(f"{path}: undecodable {STEP_TOPIC} message: {e}") from None
    try:
        links = [_link_from_json(m.data) for m in scan.topic_messages(HIL_TOPIC)]
    except (ValueError, KeyError, TypeError) as e:
        raise LogError(f"{path}: undecodable {HIL_TOPIC} message: {e}") from None
    return RunData(path, metadata, steps, links)


def _link_from_json(data: bytes) -> dict[str, Any]:
    d = json.loads(data)
    for key in HIL_FLOATS:
        d[key] = np.nan if d[key] is None else float(d[key])
    return d


def read_run(path: str | Path) -> RunData:
    """A complete log (finished, or an interrupted `.part`); a truncated, corrupted or foreign file
    raises LogError."""
    path = Path(path)
    scan = _scan(path)
    if not scan.header:
        raise LogError(f"{path}: not an MCAP file")
    if not scan.complete:
        raise LogError(f"{path}: truncated or corrupted MCAP ({scan.damage}); "
                       f"`quadnmpc log recover {path}` salvages the intact steps")
    return _run_data(path, scan)


# ---- recovery ---------------------------------------------------------------------------------

def recovered_path(src: Path) -> Path:
    """run.mcap.part -> run-recovered.mcap (and run.mcap -> run-recovered.mcap)."""
    name = src.name.removesuffix(PART).removesuffix(".mcap")
    return src.with_name(f"{name}-recovered.mcap")


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve() or (b.exists() and os.path.samefile(a, b))


def recover(src: str | Path, dst: str | Path | None = None) -> tuple[Path, int]:
    """Write a valid MCAP with every intact message and the metadata of `src` (a file whose writer
    was killed: no footer, maybe a partial last chunk). Returns the new path and the step count."""
    src = Path(src)
    scan = _scan(src)
    if not scan.header:
        raise LogError(f"{src}: not an MCAP file")
    if not any(m.name == "run" for m in scan.metadata):
        raise LogError(f"{src}: nothing to recover: no `run` metadata record before the damage ({scan.damage})")
    dst = recovered_path(src) if dst is None else Path(dst)
    if _same_file(src, dst) or _same_file(src, _temporary(dst)):
        raise LogError(f"{dst}: recover never overwrites its source")
    steps = len(scan.topic_messages(STEP_TOPIC))
    result = None if any(m.name == "result" for m in scan.metadata) else {
        "status": "recovered", "steps": str(steps), "recovered_from": src.name, "damage": scan.damage or "none"}
    _write_copy(scan, dst, result)
    return dst, steps


def _temporary(dst: Path) -> Path:
    return dst.with_name(dst.name + ".recovering")


def _write_copy(scan: _Scan, dst: Path, result: dict[str, str] | None) -> None:
    """The scanned records (and a `result` record) as a new MCAP, renamed to dst when whole."""
    tmp = _temporary(dst)
    out = _McapFile(tmp)
    try:
        _copy(scan, out.writer)
        if result is not None:
            out.writer.add_metadata("result", result)
        out.close()
    except BaseException:
        out.file.close()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, dst)


def _copy(scan: _Scan, w: Writer) -> None:
    for m in scan.metadata:
        w.add_metadata(m.name, m.metadata)
    schema_ids = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in scan.schemas.values()}
    channel_ids = {c.id: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata)
                   for c in scan.channels.values()}
    for m in scan.messages:
        if m.channel_id in channel_ids:
            w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
