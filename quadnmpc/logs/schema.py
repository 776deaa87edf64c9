"""What a quadnmpc MCAP run log holds, and how a step becomes its messages: the channel names,
the jsonschemas of /control/step and /hil/link (and the single-typed form Foxglove parses), the
JSON, Foxglove and metadata encodings. Writing is writer.py, reading reader.py, recovery recovery.py.

Channels (log time = publish time = simulated time):
  /control/step  JSON with a jsonschema: the step record of the closed loop, one message per step k
  /tf            foxglove.FrameTransform world -> base_link: the vehicle's pose
  /horizon       foxglove.PosesInFrame in world: the predicted positions X_0..X_N
  /hil/link      JSON (HIL runs only, `quadnmpc hil`): the link's record of step k (round trip, miss, losses)
Metadata records: `run` (config, certificate, versions; written at open) and `result` (at close).
"""
from __future__ import annotations

import importlib.resources
import json
import math
import subprocess
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from mcap.writer import LIBRARY_IDENTIFIER

from ..codegen.config import NU, NX

if TYPE_CHECKING:
    from ..codegen.certificate import Certificate
    from ..codegen.config import Config

STEP_TOPIC, TF_TOPIC, HORIZON_TOPIC, HIL_TOPIC = "/control/step", "/tf", "/horizon", "/hil/link"
HIL_SCHEMA_NAME = "quadnmpc.HilLink"
WORLD_FRAME, BODY_FRAME = "world", "base_link"
STEP_SCHEMA_NAME = "quadnmpc.ControlStep"
FLUSH_EVERY_S = 1.0  # simulated seconds between durable flushes (issue 4: at least once a second)
PART = ".part"
LIBRARY = f"quadnmpc {LIBRARY_IDENTIFIER}"


class Step(Protocol):
    """What a log reads of one closed-loop step (flight.closed_loop.StepRecord is one): the logs
    sit below the flight and know it only by this shape."""
    k: int
    t: float
    x: np.ndarray
    u: np.ndarray
    x_ref: np.ndarray
    value_function: float
    stage_cost: float
    solve_time_s: float
    iterations: int
    status: str
    consecutive_fallbacks: int
    lyapunov_ok: bool | None
    decrease_ratio: float
    decrease_ok: bool
    disturbance: np.ndarray
    attitude_bias: np.ndarray
    predicted_states: np.ndarray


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
        "decrease_ok": {"type": "boolean", "description": "decrease_ratio >= qn_options.decrease_alpha"},
        "disturbance": {**_floats(3), "description": "estimated world-frame acceleration d the prediction "
                                                     "model carried, m/s^2 (the controller's qn_stats.disturbance)"},
        # issue 21: the C runtime's diagnostics (absent from older logs; the casadi backend: null, "none", 0)
        "primal_infeasibility": {"type": ["number", "null"],
                                 "description": "Ipopt's unscaled constraint violation (max norm) of its returned iterate"},
        "dual_infeasibility": {"type": ["number", "null"],
                               "description": "Ipopt's unscaled dual infeasibility (max norm) of its returned iterate"},
        "kkt_ordering": {"type": "string", "enum": ["none", "stage", "amd", "mumps"],
                         "description": "how the KKT matrices were ordered: LDL's stage order, its AMD fall-back, MUMPS"},
        "inertia_corrections": {"type": "integer", "minimum": 0,
                                "description": "iterations whose KKT matrix Ipopt regularized (inertia correction)"},
        "lock_wait_s": {"type": ["number", "null"], "description": "wait for the runtime's Ipopt lock, s"},
        # issue 19: absent from older logs (b = 0)
        "attitude_bias": {**_floats(2), "description": "estimated attitude bias b (roll, pitch) the prediction "
                                                       "model's attitude loop carried, rad (qn_stats.attitude_bias)"},
    },
    "required": ["k", "t", "x", "u", "x_ref", "value_function", "stage_cost", "solve_time_s", "iterations",
                 "status", "consecutive_fallbacks", "lyapunov_ok", "decrease_ratio", "decrease_ok", "disturbance"],
    "additionalProperties": False,
}
STEP_FLOAT_ARRAYS = ("x", "u", "x_ref", "disturbance", "attitude_bias")
STEP_FLOATS = ("t", "value_function", "stage_cost", "solve_time_s", "decrease_ratio", "primal_infeasibility",
               "dual_infeasibility", "lock_wait_s")

_count = {"type": "integer", "minimum": 0}
HIL_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": HIL_SCHEMA_NAME,
    "description": "The HIL link at MPC step k (quadnmpc/hil/link.py); a null number is a non-finite one",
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


def to_ns(t: float) -> int:
    return round(t * 1e9)


def _finite(v: float) -> float | None:
    v = float(v)
    return v if math.isfinite(v) else None


def _finite_list(a: np.ndarray) -> list[float | None]:
    return [v if math.isfinite(v) else None for v in np.asarray(a, float).tolist()]


def step_json(rec: Step) -> dict[str, Any]:
    """The /control/step message of one step, as a JSON-ready dict."""
    return {
        "k": int(rec.k), "t": float(rec.t), "x": _finite_list(rec.x), "u": _finite_list(rec.u),
        "x_ref": _finite_list(rec.x_ref), "value_function": _finite(rec.value_function),
        "stage_cost": _finite(rec.stage_cost),
        "solve_time_s": _finite(rec.solve_time_s), "iterations": int(rec.iterations), "status": str(rec.status),
        "consecutive_fallbacks": int(rec.consecutive_fallbacks),
        "lyapunov_ok": None if rec.lyapunov_ok is None else bool(rec.lyapunov_ok),
        "decrease_ratio": _finite(rec.decrease_ratio), "decrease_ok": bool(rec.decrease_ok),
        "disturbance": _finite_list(rec.disturbance),
        "primal_infeasibility": _finite(rec.primal_infeasibility), "dual_infeasibility": _finite(rec.dual_infeasibility),
        "kkt_ordering": str(rec.kkt_ordering), "inertia_corrections": int(rec.inertia_corrections),
        "lock_wait_s": _finite(rec.lock_wait_s), "attitude_bias": _finite_list(rec.attitude_bias),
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


def tf_message(rec: Step, yaw: float) -> FrameTransform:
    m = FrameTransform(parent_frame_id=WORLD_FRAME, child_frame_id=BODY_FRAME)
    m.timestamp.FromNanoseconds(to_ns(rec.t))
    x = np.asarray(rec.x, float).tolist()
    m.translation.x, m.translation.y, m.translation.z = x[0:3]
    q = m.rotation
    q.x, q.y, q.z, q.w = quaternions(np.float64(x[6]), np.float64(x[7]), yaw).tolist()
    return m


def horizon_message(rec: Step, yaw: float) -> PosesInFrame:
    m = PosesInFrame(frame_id=WORLD_FRAME)
    m.timestamp.FromNanoseconds(to_ns(rec.t))
    states = np.asarray(rec.predicted_states, float).reshape(-1, NX)
    rotations = quaternions(states[:, 6], states[:, 7], yaw).tolist()
    for p, q in zip(states[:, :3].tolist(), rotations):
        pose = m.poses.add()
        pose.position.x, pose.position.y, pose.position.z = p
        pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    return m


# ---- metadata ---------------------------------------------------------------------------------

def git_commit() -> str:
    """The commit of the code that runs: a wheel's records the one it was built from (BUILD_COMMIT,
    setup.py); from source, git's HEAD, if git tracks this very file (so a package inside someone
    else's repository does not report theirs)."""
    built = importlib.resources.files("quadnmpc") / "BUILD_COMMIT"
    if built.is_file():
        return built.read_text().strip() or "unknown"
    here = Path(__file__).resolve()
    git = ["git", "-C", str(here.parent)]
    try:
        tracked = subprocess.run([*git, "ls-files", "--error-unmatch", here.name], capture_output=True, timeout=10)
        out = subprocess.run([*git, "rev-parse", "HEAD"], capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    ok = tracked.returncode == 0 and out.returncode == 0 and out.stdout.strip()
    return out.stdout.strip() if ok else "unknown"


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


def yaw_of(metadata: dict[str, str]) -> float:
    """psi from the config in the run record (held constant by the model), else 0."""
    try:
        return math.radians(float(json.loads(metadata["config"])["airframe"]["yaw_deg"]))
    except (KeyError, TypeError, ValueError):
        return 0.0


def check_strings(metadata: dict[str, str]) -> None:
    bad = [k for k, v in metadata.items() if not (isinstance(k, str) and isinstance(v, str))]
    if bad:
        raise TypeError(f"MCAP metadata must map str to str; not so for {bad}")
