"""One controller setting, read from TOML and validated before anything is built or written.

Every error names the file and the key, in one line, so the CLI can print it and exit 2.
"""
from __future__ import annotations

import dataclasses
import hashlib
import importlib.resources
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .checks import Check, at_most, boolean, c_identifier, finite, integer, interval, nonnegative, one_of, positive, \
    starts, vector

CONTROLLERS = ("proposed", "terminal")
# The C runtime's KKT solvers, as quadnmpc.h numbers them (qn_linear_solver).
LINEAR_SOLVERS = ("ldl", "mumps", "block")
# Where the growth bound of the stability certificate comes from (codegen/certificate.py).
CERTIFICATE_METHODS = ("paper", "numeric")
NX, NU = 8, 3
# The configs shipped with the package, a resource of quadnmpc.codegen: codegen/configs links to the
# checkout's configs/, a wheel holds copies. Nothing here knows where a repository is; resolved, so
# that messages name configs/paper.toml in a checkout, not the link.
SHIPPED_CONFIGS = Path(str(importlib.resources.files(__package__) / "configs")).resolve()
DEFAULT_CONFIG = SHIPPED_CONFIGS / "paper.toml"


class ConfigError(ValueError):
    """A configuration that cannot describe a controller; the message is one line."""


@dataclass(frozen=True)
class Airframe:
    tau_phi: float
    K_phi: float
    tau_theta: float
    K_theta: float
    g: float
    yaw_deg: float = 0.0

    @property
    def yaw(self) -> float:
        return math.radians(self.yaw_deg)


@dataclass(frozen=True)
class Bounds:
    thrust: tuple[float, float]
    roll_cmd_deg: tuple[float, float]
    pitch_cmd_deg: tuple[float, float]
    roll_deg: tuple[float, float]
    pitch_deg: tuple[float, float]

    @property
    def u_min(self) -> list[float]:
        return [self.thrust[0], math.radians(self.roll_cmd_deg[0]), math.radians(self.pitch_cmd_deg[0])]

    @property
    def u_max(self) -> list[float]:
        return [self.thrust[1], math.radians(self.roll_cmd_deg[1]), math.radians(self.pitch_cmd_deg[1])]

    @property
    def angle_min(self) -> list[float]:
        return [math.radians(self.roll_deg[0]), math.radians(self.pitch_deg[0])]

    @property
    def angle_max(self) -> list[float]:
        return [math.radians(self.roll_deg[1]), math.radians(self.pitch_deg[1])]


@dataclass(frozen=True)
class CertificateSettings:
    sigma: float
    lambda_: int
    rho: int
    method: str = "paper"  # the certificate codegen enforces: Theorem 2's bound or the numeric growth


@dataclass(frozen=True)
class SolverOptions:
    tol: float = 1e-8
    max_iter: int = 100
    max_cpu_time: float = 0.05
    deadline_s: float = 0.0     # wall-clock time per solve; 0: none
    print_level: int = 0
    linear_solver: str = "ldl"  # the C runtime's KKT solver (quadnmpc.h qn_linear_solver)
    decrease_alpha: float | None = None  # the bar of decrease_ok; None: certificate.decrease_alpha's default


OBSERVER_NOISE = ("acceleration_std", "disturbance_rate", "position_std", "velocity_std", "initial_disturbance_std",
                  "attitude_std", "attitude_model_std", "attitude_bias_rate", "initial_attitude_bias_std")  # [observer]


@dataclass(frozen=True)
class ObserverSettings:
    """The disturbance observer (docs/observer.md): Kalman filters on [p, v, d] and [attitude, b] per axis.
    `enabled` is the default of qn_options.disturbance_observer; the rest are its noise intensities."""
    enabled: bool = False
    acceleration_std: float = 0.5         # m/s^2, unmodelled acceleration, held over a step
    disturbance_rate: float = 0.5         # m/s^2/sqrt(s), random walk of d (its variance grows rate^2 t)
    position_std: float = 0.01            # m, measurement noise of p
    velocity_std: float = 0.05            # m/s, measurement noise of v
    initial_disturbance_std: float = 1.0  # m/s^2, uncertainty of d at a reset
    attitude_std: float = 0.005           # rad, measurement noise of phi, theta
    attitude_model_std: float = 0.02      # rad, unmodelled attitude motion over a step (the loop's order)
    attitude_bias_rate: float = 0.01      # rad/sqrt(s), random walk of the attitude bias b
    initial_attitude_bias_std: float = 0.01  # rad, uncertainty of b at a reset

    def noise(self) -> tuple[float, ...]:
        """The numbers the generated filter takes (codegen/observer.py), in OBSERVER_NOISE order."""
        return tuple(getattr(self, k) for k in OBSERVER_NOISE)


@dataclass(frozen=True)
class Scenario:
    target: tuple[float, float, float] = (0.0, 0.0, 1.0)
    tmax: float = 30.0
    tolerance: float = 1e-3
    starts: tuple[tuple[float, float, float], ...] = ()


@dataclass(frozen=True)
class Config:
    name: str
    controller: str
    airframe: Airframe
    delta: float
    horizon: int
    Q: tuple[float, ...]
    R: tuple[float, ...]
    bounds: Bounds
    certificate: CertificateSettings
    solver: SolverOptions = field(default_factory=SolverOptions)
    scenario: Scenario = field(default_factory=Scenario)
    observer: ObserverSettings = field(default_factory=ObserverSettings)
    source: str = "<built-in>"
    path: str = ""  # the file it was read from (source may add "with overrides")

    def replace(self, **changes: Any) -> "Config":
        """A copy with some top-level fields changed (CLI flags override the file)."""
        return dataclasses.replace(self, **changes)

    def variant(self, controller: str) -> str:
        """The generated variant's name: <config>_<controller>, a valid C identifier."""
        return f"{self.name}_{controller}"

    def as_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d.pop("source")
        d.pop("path")
        return d

    @property
    def digest(self) -> str:
        """SHA-256 of every number that shapes the OCP; the generated code carries it (the C and
        HIL backends compare it with a config whose run-time options may differ from the file's)."""
        d = self._descriptor_dict()
        d.pop("solver")
        d["certificate"].pop("method")  # which certificate is enforced does not shape the OCP
        d["observer"].pop("enabled")    # a default option, like [solver]; the noise is generated data
        return _sha256(d)

    @property
    def descriptor_digest(self) -> str:
        """SHA-256 of every config value that reaches a descriptor: the OCP's numbers, the [solver]
        defaults and the whole [certificate] table (its method picks alpha_N); generated/manifest.json
        records it per variant, so a changed tol makes generated/ stale (emit.stale)."""
        return _sha256(self._descriptor_dict())

    def _descriptor_dict(self) -> dict[str, Any]:
        d = self.as_dict()
        for k in ("name", "controller", "scenario"):
            d.pop(k)
        return d


def _sha256(d: dict[str, Any]) -> str:
    return hashlib.sha256(json.dumps(d, sort_keys=True).encode()).hexdigest()


# ---- validation -------------------------------------------------------------------------------

# The solver options as the C runtime checks them (options.c qn_options_valid, qn_options): one table
# for the config, the Python binding and the CLI flags.
SOLVER_OPTIONS: dict[str, tuple[Check, Any]] = {
    "tol": (positive, 1e-8), "max_iter": (integer(0), 100),
    "max_cpu_time": (positive, 0.05), "deadline_s": (nonnegative, 0.0), "print_level": (integer(0, 9), 0),
    "linear_solver": (one_of(*LINEAR_SOLVERS), "ldl"), "decrease_alpha": (at_most(1.0), None),
}


def solver_option_error(key: str, value: Any) -> str | None:
    """What is wrong with one solver option, as the config reports it, or None."""
    return SOLVER_OPTIONS[key][0](value)


# section -> key -> (check, default or REQUIRED)
REQUIRED = object()
SCHEMA: dict[str | None, dict[str, tuple[Check, Any]]] = {
    None: {"controller": (one_of(*CONTROLLERS), "proposed"), "name": (c_identifier, None)},
    "airframe": {
        "tau_phi": (positive, REQUIRED), "K_phi": (positive, REQUIRED),
        "tau_theta": (positive, REQUIRED), "K_theta": (positive, REQUIRED),
        "g": (positive, REQUIRED), "yaw_deg": (finite, 0.0),
    },
    "mpc": {"delta": (positive, REQUIRED), "horizon": (integer(2), REQUIRED)},
    # > 0, as qn_set_weights requires (a zero q also leaves the numeric certificate's DARE unsolvable)
    "weights": {"Q": (vector(NX, positive), REQUIRED), "R": (vector(NU, positive), REQUIRED)},
    "bounds": {k: (interval, REQUIRED) for k in ("thrust", "roll_cmd_deg", "pitch_cmd_deg", "roll_deg", "pitch_deg")},
    "certificate": {"sigma": (positive, REQUIRED), "lambda": (integer(2), REQUIRED), "rho": (integer(1), 1),
                    "method": (one_of(*CERTIFICATE_METHODS), "paper")},
    "solver": SOLVER_OPTIONS,
    "scenario": {
        "target": (vector(3, finite), [0.0, 0.0, 1.0]), "tmax": (positive, 30.0),
        "tolerance": (positive, 1e-3), "starts": (starts, []),
    },
    "observer": {
        "enabled": (boolean, ObserverSettings.enabled),
        **{k: (positive, getattr(ObserverSettings, k)) for k in OBSERVER_NOISE},
    },
}
OPTIONAL_SECTIONS = {"solver", "scenario", "observer"}


def _validated(raw: dict[str, Any], source: str) -> dict[str | None, dict[str, Any]]:
    def fail(key: str, msg: str) -> ConfigError:
        return ConfigError(f"{source}: {key}: {msg}")

    out: dict[str | None, dict[str, Any]] = {}
    for key in raw:
        if key not in SCHEMA and key not in SCHEMA[None]:
            known = ", ".join([*SCHEMA[None]] + [f"[{k}]" for k in SCHEMA if k])
            raise fail(key, f"unknown key (known: {known})")
    for section, keys in SCHEMA.items():
        table = raw if section is None else raw.get(section, {} if section in OPTIONAL_SECTIONS else None)
        if table is None:
            raise fail(f"[{section}]", "missing section")
        if section is not None and not isinstance(table, dict):
            raise fail(f"[{section}]", "must be a table")
        if section is not None:
            for key in table:
                if key not in keys:
                    raise fail(f"[{section}] {key}", f"unknown key (known: {', '.join(keys)})")
        values: dict[str, Any] = {}
        for key, (check, default) in keys.items():
            name = key if section is None else f"[{section}] {key}"
            if key not in table:
                if default is REQUIRED:
                    raise fail(name, "missing value")
                values[key] = default
                continue
            if (msg := check(table[key])) is not None:
                raise fail(name, msg)
            values[key] = table[key]
        out[section] = values
    return out


def _hover_refusal(bounds: dict[str, Any], g: float) -> tuple[str, str] | None:
    """The level hover strictly inside the bounds (thrust g, zero commands and attitudes), as
    qn_set_input_bounds requires of bounds set at run time: else no equilibrium is feasible and the
    vehicle flies with its inputs on the bounds into the ground."""
    level = ((k, 0.0, "at 0") for k in ("roll_cmd_deg", "pitch_cmd_deg", "roll_deg", "pitch_deg"))
    for key, hover, what in (("thrust", g, f"thrust g = {g:g}"), *level):
        lo, hi = bounds[key]
        if not lo < hover < hi:
            return f"[bounds] {key}", f"must hold the hover ({what}) strictly inside (got {[lo, hi]!r})"
    return None


def from_dict(raw: dict[str, Any], name: str, source: str = "<dict>") -> Config:
    """Validate a parsed TOML document and build the Config; its `name` key, when given, names the
    variants instead of `name`."""
    v = _validated(raw, source)
    if (refusal := _hover_refusal(v["bounds"], v["airframe"]["g"])) is not None:
        raise ConfigError(f"{source}: {refusal[0]}: {refusal[1]}")
    name = v[None]["name"] or name
    a, m, w, b, c, s, sc, ob = (v[k] for k in ("airframe", "mpc", "weights", "bounds", "certificate", "solver",
                                               "scenario", "observer"))
    fl = lambda xs: tuple(float(x) for x in xs)  # noqa: E731
    return Config(
        name=name,
        controller=v[None]["controller"],
        airframe=Airframe(**{k: float(x) for k, x in a.items()}),
        delta=float(m["delta"]),
        horizon=int(m["horizon"]),
        Q=fl(w["Q"]),
        R=fl(w["R"]),
        bounds=Bounds(**{k: fl(x) for k, x in b.items()}),
        certificate=CertificateSettings(sigma=float(c["sigma"]), lambda_=c["lambda"], rho=c["rho"],
                                        method=c["method"]),
        solver=SolverOptions(tol=float(s["tol"]), max_iter=s["max_iter"],
                             max_cpu_time=float(s["max_cpu_time"]), deadline_s=float(s["deadline_s"]),
                             print_level=s["print_level"], linear_solver=s["linear_solver"],
                             decrease_alpha=None if s["decrease_alpha"] is None else float(s["decrease_alpha"])),
        scenario=Scenario(target=fl(sc["target"]), tmax=float(sc["tmax"]), tolerance=float(sc["tolerance"]),
                          starts=tuple(fl(p) for p in sc["starts"])),
        observer=ObserverSettings(enabled=ob["enabled"], **{k: float(x) for k, x in ob.items() if k != "enabled"}),
        source=source,
    )


def read_toml(p: Path, error: type[ValueError] = ConfigError) -> dict[str, Any]:
    """A TOML file as a dict; a missing, unreadable or malformed file raises one line of `error`."""
    try:
        return tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise error(f"{p}: no such file") from None
    except (OSError, UnicodeDecodeError) as e:
        raise error(f"{p}: cannot read: {e}") from None
    except tomllib.TOMLDecodeError as e:
        raise error(f"{p}: not valid TOML: {e}") from None


def load(path: str | Path | None = None, overrides: dict[str, Any] | None = None) -> Config:
    """Read and validate a TOML config (default: the shipped paper.toml). `overrides` maps
    "section.key" (or "controller") to a value that replaces the file's, validated the same way."""
    p = Path(path) if path is not None else DEFAULT_CONFIG
    raw = read_toml(p)
    name = p.stem.replace("-", "_")
    if "name" not in raw and c_identifier(name) is not None:
        raise ConfigError(f"{p}: file name {p.stem!r} must make a C identifier (ASCII letters, digits, _), "
                          "or give the variants a `name` key")
    source = str(p)
    for dotted, value in (overrides or {}).items():
        if value is None:
            continue
        section, _, key = dotted.rpartition(".")
        table = raw.setdefault(section, {}) if section else raw
        if not isinstance(table, dict):
            raise ConfigError(f"{p}: [{section}]: must be a table")
        table[key] = value
        source = f"{p} with overrides"
    return dataclasses.replace(from_dict(raw, name, source), path=str(p))
