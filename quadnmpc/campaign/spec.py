"""A Monte Carlo campaign's spec (TOML) and the cases it expands to.

    [campaign]
    name = "smoke"                       # default: the spec file's; one folder name (logs/campaigns/<name>)
    configs = ["../paper.toml"]          # relative to the spec file; default configs/paper.toml
    controllers = ["proposed", "terminal"]
    backend = "c"                        # or "casadi"
    seed = 1                             # of every random axis
    observer = [false, true]             # the disturbance observer off/on (default: the config's)
    weights = [80, 80, 120, 80, 80, 100, 10, 10, 0.014, 1.5, 1.2]  # optional: q1..q8, r1..r3 flown at run time

    [starts]                             # exactly one of:
    list = [[2.0, 1.0, 2.0]]             #   positions, at rest
    box = { lo = [-3, -3, -2], hi = [3, 3, 4], samples = 20 }          # uniform in a box
    sphere = { center = [0, 0, 1], radius = 2.0, samples = 20 }        # uniform on a sphere

    [plant]                              # the run flags of `quadnmpc run`; an axis is a value, a list,
    kind = "rk4"                         # { range = [lo, hi, step] } or { uniform = [lo, hi], samples = n }
    tau_scale = [0.8, 1.2]
    gain_scale = { range = [0.8, 1.2, 0.2] }
    disturbance = [[0.0, 0.0, 0.0]]
    noise_std = 0.0
    delay = [false, true]

  RotorPy (kind = "rotorpy"): `vehicle` is an axis (or `configs` is a table vehicle -> config, so
  each vehicle flies its own config), and so are `wind` ([wx, wy, wz] m/s or a list of them) or
  `wind_speed` x `wind_heading_deg` (horizontal wind, heading from +x towards +y), `gust`
  ("none", "sinusoid"), `gust_amplitude` and `gust_frequency`:

    [campaign]
    configs = { hummingbird = "../rotorpy_hummingbird.toml", crazyflie = "../rotorpy_crazyflie.toml" }
    [plant]
    kind = "rotorpy"
    wind_speed = { range = [0.0, 6.0, 1.0] }
    wind_heading_deg = [0.0, 45.0, 90.0]

    [stop]
    tmax = 30.0                          # default: the config's
    tolerance = 0.001                    # default: the config's
    window = 10.0                        # s, for the fixed-window error

    [log]
    mcap = "failures"                    # "none" (default), "failures" or "all"

A case is one flight: the product of configs x controllers x observer x starts x every plant axis. Its key is
a hash of everything that shapes the flight, so `--resume` can tell which cases are done.
Validation is the configs': one line naming the key (CampaignError).
"""
from __future__ import annotations

import dataclasses
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..flight.backends import BACKENDS
from ..codegen.certificate import weight_refusal
from ..codegen.config import CONTROLLERS, DEFAULT_CONFIG, NU, NX, Config, ConfigError, load, read_toml
from ..flight.plants import GUSTS, PLANTS, VEHICLES, PlantOptionError, PlantOptions, default_dt

LOG_MODES = ("none", "failures", "all")
# The name is the folder logs/campaigns/<name>: one path component, never . or .. (nor hidden)
NAME = re.compile(r"[A-Za-z0-9_][A-Za-z0-9_.-]*")
PLANT_AXES = ("tau_scale", "gain_scale", "disturbance", "noise_std", "delay", "seed",
              "vehicle", "wind", "gust", "gust_amplitude", "gust_frequency")
VECTOR_AXES = ("disturbance", "wind", "gust_amplitude", "gust_frequency")
WIND_POLAR = ("wind_speed", "wind_heading_deg")  # a horizontal wind axis, instead of `wind`
SECTIONS = {"campaign": ("name", "configs", "controllers", "backend", "seed", "observer", "weights"),
            "starts": ("list", "box", "sphere"),
            "plant": ("kind", "dt", *PLANT_AXES, *WIND_POLAR),
            "stop": ("tmax", "tolerance", "window"),
            "log": ("mcap",)}


class CampaignError(ValueError):
    """A bad campaign spec; the message is one line naming the file and the key."""


@dataclass(frozen=True)
class Case:
    """One flight of a campaign."""
    config: str                            # path of the controller config
    controller: str
    backend: str
    start: tuple[float, float, float]      # at rest
    plant: PlantOptions
    tmax: float
    tolerance: float
    window: float
    observer: bool | None = None           # the disturbance observer on/off; None: the config's
    weights: tuple[float, ...] | None = None  # run-time q1..q8, r1..r3 ([campaign] weights, --weights)

    @property
    def key(self) -> str:
        """A hash of everything that shapes the flight (the resume key)."""
        blob = json.dumps(self.as_json(), sort_keys=True)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def as_json(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["plant"] = self.plant.as_json()
        if self.observer is None:  # the keys of specs without the axis stay what they were
            d.pop("observer")
        if self.weights is None:  # the resume keys of campaigns without weights stay as they were
            d.pop("weights")
        return d

    def columns(self) -> dict[str, Any]:
        """The case as the row's columns, named like `quadnmpc run`'s flags."""
        p = self.plant
        return {"key": self.key, "config": Path(self.config).stem, "controller": self.controller,
                "backend": self.backend, "plant": p.kind, "start_x": self.start[0], "start_y": self.start[1],
                "start_z": self.start[2], "tau_scale": p.tau_scale, "gain_scale": p.gain_scale,
                "disturbance_x": p.disturbance[0], "disturbance_y": p.disturbance[1],
                "disturbance_z": p.disturbance[2], "noise_std": p.noise_std, "seed": p.seed, "delay": p.delay,
                "vehicle": p.vehicle, "wind_x": p.wind[0], "wind_y": p.wind[1], "wind_z": p.wind[2],
                "wind_speed": round(float(np.linalg.norm(p.wind)), 9),
                "wind_heading_deg": round(float(np.degrees(np.arctan2(p.wind[1], p.wind[0]))), 9), "gust": p.gust,
                "tmax": self.tmax, "tolerance": self.tolerance,
                "observer": "config" if self.observer is None else ("on" if self.observer else "off")}


@dataclass(frozen=True)
class Spec:
    name: str
    source: str
    cases: tuple[Case, ...]
    log_mode: str


def load_spec(path: str | Path, weights: list[float] | None = None) -> Spec:
    """The campaign of a spec file; `weights` (q1..q8, r1..r3, `--weights`) replace its [campaign] weights."""
    p = Path(path)
    raw = read_toml(p, CampaignError)
    if weights is not None:
        raw.setdefault("campaign", {})["weights"] = list(weights)
    return _Parser(p, raw).spec()


class _Parser:
    def __init__(self, path: Path, raw: dict[str, Any]):
        self.path, self.raw = path, raw

    def fail(self, key: str, msg: str) -> CampaignError:
        return CampaignError(f"{self.path}: {key}: {msg}")

    def section(self, name: str) -> dict[str, Any]:
        s = self.raw.get(name, {})
        if not isinstance(s, dict):
            raise self.fail(f"[{name}]", "must be a table")
        for key in s:
            if key not in SECTIONS[name]:
                raise self.fail(f"[{name}] {key}", f"unknown key (known: {', '.join(SECTIONS[name])})")
        return s

    def spec(self) -> Spec:
        for name in self.raw:
            if name not in SECTIONS:
                raise self.fail(f"[{name}]", f"unknown section (known: {', '.join(SECTIONS)})")
        c = self.section("campaign")
        name = c.get("name", self.path.stem)
        if not isinstance(name, str) or NAME.fullmatch(name) is None:
            raise self.fail("[campaign] name", "must be one folder name: ASCII letters, digits, _, - and ., not "
                                               f"starting with . (got {name!r})")
        configs = self.configs(c)
        controllers = self.strings(c, "campaign", "controllers", CONTROLLERS)
        backend = c.get("backend", "c")
        if backend not in BACKENDS:
            raise self.fail("[campaign] backend", f"must be one of {', '.join(BACKENDS)} (got {backend!r})")
        observers = c.get("observer", [None])
        if not isinstance(observers, list) or not observers or not all(isinstance(x, bool) or x is None
                                                                         for x in observers):
            raise self.fail("[campaign] observer", f"must be a non-empty list of true/false (got {observers!r})")
        seed = c.get("seed", 0)
        if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
            raise self.fail("[campaign] seed", f"must be an integer >= 0 (got {seed!r})")
        rng = np.random.default_rng(seed)
        starts = self.starts(rng)
        plants = self.plants(rng)
        stop, log = self.section("stop"), self.section("log")
        mode = log.get("mcap", "none")
        if mode not in LOG_MODES:
            raise self.fail("[log] mcap", f"must be one of {', '.join(LOG_MODES)} (got {mode!r})")
        cases = []
        for vehicle, config in configs:
            try:
                cfg = load(config)
            except ConfigError as e:
                raise self.fail("[campaign] configs", str(e)) from None
            tmax = self.positive(stop, "tmax", cfg.scenario.tmax)
            tolerance = self.positive(stop, "tolerance", cfg.scenario.tolerance)
            window = self.positive(stop, "window", min(10.0, tmax))
            flown = plants if vehicle is None else [dataclasses.replace(p, vehicle=vehicle) for p in plants]
            for plant in flown:
                try:
                    plant.validate(cfg.delta)
                except PlantOptionError as e:
                    raise self.fail("[plant]", str(e)) from None
            weights = self.weights(c, cfg, controllers)
            cases += [Case(config, controller, backend, start, plant, tmax, tolerance, window, observer, weights)
                      for controller, observer, start, plant in itertools.product(controllers, observers, starts, flown)]
        return Spec(name, str(self.path), tuple(cases), mode)

    def weights(self, c: dict[str, Any], cfg: Config, controllers: list[str]) -> tuple[float, ...] | None:
        """[campaign] weights: 11 numbers the runtime takes for every controller (weight_refusal)."""
        if "weights" not in c:
            return None
        w = c["weights"]
        if not isinstance(w, list) or len(w) != NX + NU or not all(
                isinstance(x, (int, float)) and not isinstance(x, bool) for x in w):
            raise self.fail("[campaign] weights", f"must be a list of {NX + NU} numbers q1..q8, r1..r3 (got {w!r})")
        for controller in controllers:
            if (line := weight_refusal(cfg, controller, w[:NX], w[NX:])) is not None:
                raise self.fail("[campaign] weights", f"for {cfg.variant(controller)}: {line}")
        return tuple(float(x) for x in w)

    def configs(self, c: dict[str, Any]) -> list[tuple[str | None, str]]:
        """(vehicle, config path) pairs: a list of configs (vehicle None: the [plant] axis says), or a
        table vehicle -> config, so that each RotorPy vehicle flies its own config."""
        if "configs" not in c:
            return [(None, str(DEFAULT_CONFIG))]
        v = c["configs"]
        if isinstance(v, dict):
            bad = [k for k, f in v.items() if k not in VEHICLES or not isinstance(f, str)]
            if not v or bad:
                raise self.fail("[campaign] configs", f"a table maps a vehicle ({', '.join(VEHICLES)}) to a "
                                                      f"config file (got {v!r})")
            if "vehicle" in self.raw.get("plant", {}):
                raise self.fail("[plant] vehicle", "the vehicles are the keys of [campaign] configs")
            return [(k, str((self.path.parent / f).resolve())) for k, f in v.items()]
        return [(None, str((self.path.parent / f).resolve())) for f in self.strings(c, "campaign", "configs", None)]

    def strings(self, s: dict[str, Any], section: str, key: str, allowed: tuple[str, ...] | None) -> list[str]:
        v = s.get(key, list(allowed or ()))
        if not isinstance(v, list) or not v or not all(isinstance(x, str) for x in v):
            raise self.fail(f"[{section}] {key}", f"must be a non-empty list of strings (got {v!r})")
        bad = [x for x in v if allowed is not None and x not in allowed]
        if bad:
            raise self.fail(f"[{section}] {key}", f"{bad[0]!r} is not one of {', '.join(allowed or ())}")
        return v

    def positive(self, s: dict[str, Any], key: str, default: float) -> float:
        v = s.get(key, default)
        if not _number(v) or v <= 0:
            raise self.fail(f"[stop] {key}", f"must be a number > 0 (got {v!r})")
        return float(v)

    def starts(self, rng: np.random.Generator) -> list[tuple[float, float, float]]:
        s = self.section("starts")
        if len(s) != 1:
            raise self.fail("[starts]", "needs exactly one of list, box, sphere")
        kind, v = next(iter(s.items()))
        key = f"[starts] {kind}"
        if kind == "list":
            if not isinstance(v, list) or not v or not all(_vector(p, 3) for p in v):
                raise self.fail(key, f"must be a non-empty list of [x, y, z] (got {v!r})")
            return [tuple(float(x) for x in p) for p in v]
        if not isinstance(v, dict):
            raise self.fail(key, "must be a table")
        n = v.get("samples")
        if not isinstance(n, int) or isinstance(n, bool) or n < 1:
            raise self.fail(f"{key}.samples", f"must be an integer >= 1 (got {n!r})")
        if kind == "box":
            lo, hi = v.get("lo"), v.get("hi")
            if not (_vector(lo, 3) and _vector(hi, 3)) or not all(a <= b for a, b in zip(lo, hi)):
                raise self.fail(key, f"needs lo and hi, 3 numbers each, lo <= hi (got {v!r})")
            return [tuple(float(x) for x in p) for p in rng.uniform(lo, hi, size=(n, 3))]
        center, radius = v.get("center"), v.get("radius")
        if not _vector(center, 3) or not _number(radius) or radius <= 0:
            raise self.fail(key, f"needs center (3 numbers) and radius > 0 (got {v!r})")
        d = rng.standard_normal((n, 3))
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return [tuple(float(x) for x in np.asarray(center) + radius * u) for u in d]

    def plants(self, rng: np.random.Generator) -> list[PlantOptions]:
        s = self.section("plant")
        kind = s.get("kind", "euler")
        if kind not in PLANTS:
            raise self.fail("[plant] kind", f"must be one of {', '.join(PLANTS)} (got {kind!r})")
        dt = s.get("dt", default_dt(kind))
        if not _number(dt):
            raise self.fail("[plant] dt", f"must be a number (got {dt!r})")
        axes = {name: self.axis(name, s[name], rng) for name in PLANT_AXES if name in s}
        if any(k in s for k in WIND_POLAR):
            if "wind" in s:
                raise self.fail("[plant] wind", "give wind or wind_speed (with wind_heading_deg), not both")
            speeds, headings = (self.axis(k, s.get(k, 0.0), rng) for k in WIND_POLAR)
            winds = [(round(sp * math.cos(math.radians(h)), 12) + 0.0, round(sp * math.sin(math.radians(h)), 12) + 0.0,
                      0.0) for sp, h in itertools.product(speeds, headings)]
            axes["wind"] = list(dict.fromkeys(winds))  # still air once, not once per heading
        names = list(axes)
        return [PlantOptions(kind=kind, dt=float(dt), **dict(zip(names, values)))
                for values in itertools.product(*(axes[n] for n in names))]

    def axis(self, name: str, v: Any, rng: np.random.Generator) -> list[Any]:
        """An axis' values: one value, a list, {range = [lo, hi, step]} or {uniform = [lo, hi], samples}."""
        key = f"[plant] {name}"
        if isinstance(v, dict):
            if "range" in v and len(v) == 1 and _vector(v["range"], 3) and v["range"][2] > 0:
                lo, hi, step = v["range"]
                values = list(np.arange(lo, hi + step / 2, step))
            elif set(v) == {"uniform", "samples"} and _vector(v["uniform"], 2) and isinstance(v["samples"], int) \
                    and v["samples"] >= 1:
                values = list(rng.uniform(*v["uniform"], size=v["samples"]))
            else:
                raise self.fail(key, f"must be {{range = [lo, hi, step]}} or {{uniform = [lo, hi], samples = n}} "
                                     f"(got {v!r})")
        else:
            values = v if isinstance(v, list) and (name not in VECTOR_AXES or (v and isinstance(v[0], list))) else [v]
        if not values:
            raise self.fail(key, "must not be empty")
        out = []
        for x in values:
            if name in VECTOR_AXES:
                if not _vector(x, 3):
                    raise self.fail(key, f"must be [x, y, z] or a list of them (got {x!r})")
                out.append(tuple(float(a) for a in x))
            elif name in ("vehicle", "gust"):
                choices = VEHICLES if name == "vehicle" else GUSTS
                if x not in choices:
                    raise self.fail(key, f"must be one of {', '.join(choices)} (got {x!r})")
                out.append(x)
            elif name == "delay":
                if not isinstance(x, bool):
                    raise self.fail(key, f"must be true or false (got {x!r})")
                out.append(x)
            elif name == "seed":
                if not isinstance(x, int) or isinstance(x, bool):
                    raise self.fail(key, f"must be an integer (got {x!r})")
                out.append(x)
            else:
                if not _number(x):
                    raise self.fail(key, f"must be a number (got {x!r})")
                out.append(round(float(x), 12))  # a range's steps, as the user wrote them
        return out


def _number(v: Any) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _vector(v: Any, n: int) -> bool:
    return isinstance(v, list) and len(v) == n and all(_number(x) for x in v)
