"""RotorPy's vehicles in wind, with the C backend (docs/real_air.md): the steady offset in constant
wind, the RMS error in a sinusoidal gust, the same with state noise, each with the disturbance
observer off and on, both controllers.

    .venv/bin/python bench/real_air.py [--tmax 20] [--only NAME] [--json build/real_air.json]

Constant wind: from the config's start (0, 0, 0) to its target (2, 1, 1); offset_mm is the mean
distance to the target over the last 2 s. Gust: hovering at the target from the start, RotorPy's
SinusoidWind of (3, 2, 0) m/s at (0.1, 0.2, 0) Hz; rms_mm over the whole flight. Noise: the same
flights with Gaussian measurement noise on every state (--noise-std); the estimate's ripple is the
standard deviation of each axis of the estimate (d, and the attitude bias b) over the last 2 s (the
largest axis).
No flight stops at the tolerance: every one flies --tmax seconds.
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadnmpc.codegen.config import load
from quadnmpc.flight.backends import make_controller
from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.flight.fly import fly
from quadnmpc.flight.metrics import HOLD_WINDOW_S
from quadnmpc.flight.plants import PlantOptions, default_dt

REPO = Path(__file__).resolve().parent.parent  # the checkout this benchmark runs in

FLIGHTS = {  # name: (vehicle, wind, gust, start at the target, noise_std)
    "hummingbird wind 3": ("hummingbird", (3.0, 0.0, 0.0), "none", False, 0.0),
    "hummingbird wind (5, 2, 0)": ("hummingbird", (5.0, 2.0, 0.0), "none", False, 0.0),
    "crazyflie wind 2": ("crazyflie", (2.0, 0.0, 0.0), "none", False, 0.0),
    "hummingbird gust": ("hummingbird", (0.0, 0.0, 0.0), "sinusoid", True, 0.0),
    "hummingbird wind 3, noise": ("hummingbird", (3.0, 0.0, 0.0), "none", False, None),
    "hummingbird gust, noise": ("hummingbird", (0.0, 0.0, 0.0), "sinusoid", True, None),
}


def flight(name: str, controller: str, observer: bool, tmax: float, noise: float, out: Path) -> dict:
    vehicle, wind, gust, at_target, noise_std = FLIGHTS[name]
    cfg = load(REPO / "configs" / f"rotorpy_{vehicle}.toml")
    ctl = make_controller(cfg, controller, "c")
    ctl.set_options(disturbance_observer=observer)
    x_ref = hover_reference(cfg.scenario.target)
    x0 = x_ref.copy() if at_target else np.r_[cfg.scenario.starts[0], np.zeros(5)]
    opts = PlantOptions(kind="rotorpy", dt=default_dt("rotorpy"), vehicle=vehicle, wind=wind, gust=gust,
                        noise_std=noise if noise_std is None else noise_std, seed=1)
    result, _ = fly(cfg, controller, "c", x0, x_ref, tmax, None, opts, out / "f.mcap", progress=False, ctl=ctl)
    h = result.holding
    t = np.array([r.t for r in result.records])
    last = t >= t[-1] - HOLD_WINDOW_S + 1e-9
    d = np.array([r.disturbance for r in result.records])
    b = np.array([r.attitude_bias for r in result.records])
    return {"flight": name, "controller": controller, "observer": observer, "noise_std": opts.noise_std,
            "offset_mm": h["offset_mm"], "final_error_mm": h["final_error_mm"], "rms_mm": result.metrics.rms_mm,
            "saturated_steps": h["saturated_steps"], "fallbacks": result.fallbacks,
            "d_last": d[-1].tolist(), "d_ripple": float(d[last].std(axis=0).max()),
            "b_last": b[-1].tolist(), "b_ripple": float(b[last].std(axis=0).max()),
            "ta_ms": result.metrics.ta_ms}


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--tmax", type=float, default=20.0)
    p.add_argument("--noise-std", type=float, default=0.002, help="for the noise flights")
    p.add_argument("--only", action="append", choices=list(FLIGHTS))
    p.add_argument("--observer", choices=("off", "on", "both"), default="both")
    p.add_argument("--json", type=Path)
    args = p.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.only or FLIGHTS:
            for controller in ("proposed", "terminal"):
                for observer in {"off": (False,), "on": (True,), "both": (False, True)}[args.observer]:
                    r = flight(name, controller, observer, args.tmax, args.noise_std, Path(tmp))
                    rows.append(r)
                    ripple = f", ripple d {r['d_ripple']:.4f} m/s^2, b {1e3 * r['b_ripple']:.3f} mrad" if observer else ""
                    print(f"{name:28s} {controller:8s} observer {'on ' if observer else 'off'}: "
                          f"offset {r['offset_mm']:8.2f} mm, rms {r['rms_mm']:7.1f} mm, final {r['final_error_mm']:8.2f} mm, "
                          f"{r['saturated_steps']} saturated, {r['fallbacks']} fallbacks{ripple}", flush=True)
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
