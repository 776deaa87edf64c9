"""Ipopt 3.11's warm-start options, studied with the C library (docs/benchmarks.md, "Fewer iterations").

Each candidate adds Ipopt options to the generated ones (build/bin/bench_c --ipopt / --warm: set at
create, or before every warm solve), and flies the six [scenario] starts of configs/paper.toml on the
Euler plant (11), both controllers, with a CPU budget out of reach (a loaded machine must not turn
a slow solve into a fallback: a fallback here is a solve that ran out of iterations). Printed per
candidate: Ipopt iterations per step, the most of one solve, fallbacks, steps to 1 mm, and the
largest difference of the applied inputs from the generated options' flights. Not a test.

    .venv/bin/python bench/warm_start_study.py [--only NAME ...]
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from quadnmpc.codegen.config import CONTROLLERS, DEFAULT_CONFIG, load

REPO = Path(__file__).resolve().parent.parent  # the checkout this study runs in

PUSH = ("warm_start_bound_push", "warm_start_bound_frac", "warm_start_slack_bound_push",
        "warm_start_slack_bound_frac")
# name -> (options at create, options before every warm solve)
CANDIDATES: dict[str, tuple[list[str], list[str]]] = {
    "generated (baseline)": ([], []),
    "bound pushes 1e-6": ([], [f"{o}=1e-6" for o in PUSH]),
    "bound pushes 1e-3": ([], [f"{o}=1e-3" for o in PUSH]),
    "multiplier push 1e-6": ([], ["warm_start_mult_bound_push=1e-6"]),
    "multiplier push 1e-3": ([], ["warm_start_mult_bound_push=1e-3"]),
    "mu_init 2e-5": ([], ["mu_init=2e-5"]),
    "mu_init 1e-4": ([], ["mu_init=1e-4"]),
    "accept_every_trial_step": ([], ["accept_every_trial_step=yes"]),
    "mu_linear_decrease_factor 0.1": ([], ["mu_linear_decrease_factor=0.1"]),
    "mu_linear_decrease_factor 0.05": ([], ["mu_linear_decrease_factor=0.05"]),
    "mu_superlinear_decrease_power 1.9": ([], ["mu_superlinear_decrease_power=1.9"]),
    "barrier_tol_factor 1": ([], ["barrier_tol_factor=1"]),
    "barrier_tol_factor 100": ([], ["barrier_tol_factor=100"]),
    "fast_step_computation": (["fast_step_computation=yes"], []),
    "nlp_scaling_method none": (["nlp_scaling_method=none"], []),
    "mu_superlinear_decrease_power 1.99": ([], ["mu_superlinear_decrease_power=1.99"]),
    "power 1.9, all solves": (["mu_superlinear_decrease_power=1.9"], []),
    "power 1.9, barrier_tol_factor 100": ([], ["mu_superlinear_decrease_power=1.9", "barrier_tol_factor=100"]),
    "power 1.9, mu_init 1e-5": ([], ["mu_superlinear_decrease_power=1.9", "mu_init=1e-5"]),
    "power 1.9, mu_init 2e-4": ([], ["mu_superlinear_decrease_power=1.9", "mu_init=2e-4"]),
    "power 1.9, mu_linear_decrease_factor 0.1": ([], ["mu_superlinear_decrease_power=1.9",
                                                      "mu_linear_decrease_factor=0.1"]),
    "power 1.9, fast_step_computation": (["fast_step_computation=yes"], ["mu_superlinear_decrease_power=1.9"]),
    # the fourth pass (22 Dec), on top of what is generated since: every solve, cold ones too
    "barrier_tol_factor 300": (["barrier_tol_factor=300"], []),
    "barrier_tol_factor 1000": (["barrier_tol_factor=1000"], []),
    "barrier_tol_factor 3000": (["barrier_tol_factor=3000"], []),
    "barrier_tol_factor 10000": (["barrier_tol_factor=10000"], []),
    "adaptive, loqo": (["mu_strategy=adaptive", "mu_oracle=loqo"], []),
    # the fifth pass (22 Dec): the line search and the step, warm solves
    "tau_min 0.999": ([], ["tau_min=0.999"]),
    "max_soc 0": ([], ["max_soc=i:0"]),
    "alpha_for_y safer-min-dual-infeas": ([], ["alpha_for_y=safer-min-dual-infeas"]),
    "alpha_for_y bound-mult": ([], ["alpha_for_y=bound-mult"]),
    "kappa_d 0": ([], ["kappa_d=0"]),
    "watchdog off": ([], ["watchdog_shortened_iter_trigger=i:0"]),
    "kappa_sigma 1e3 (generated in the fifth pass; withdrawn: RotorPy's wind)": ([], ["kappa_sigma=1e3"]),
    "kappa_sigma 100": ([], ["kappa_sigma=100"]),
    "kappa_sigma 1e4": ([], ["kappa_sigma=1e4"]),
    # the sixth pass (22 Dec): the barrier problem warm solves end on (mu_target; 3.11's monotone
    # update floors mu at max(mu_target, tol / (barrier_tol_factor + 1)) = 1e-11 without it)
    "mu_target 1e-10": ([], ["mu_target=1e-10"]),
    "mu_target 5e-10": ([], ["mu_target=5e-10"]),
    "mu_target 1e-9": ([], ["mu_target=1e-9"]),
    "mu_target 2e-9": ([], ["mu_target=2e-9"]),
    "mu_target 5e-9": ([], ["mu_target=5e-9"]),
}


def fly(bench_c: str, variant: str, target: list[float], starts: list[list[float]], create: list[str], warm: list[str],
        inputs: Path) -> dict[str, str]:
    argv = [bench_c, "--max-cpu-time", "100", "--inputs", str(inputs)]
    for o in create:
        argv += ["--ipopt", o]
    for o in warm:
        argv += ["--warm", o]
    argv += [variant, "ldl", *map(str, target), *(str(v) for s in starts for v in s)]
    words = subprocess.run(argv, capture_output=True, text=True, check=True).stdout.split()
    return dict(zip(words[::2], words[1::2]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--only", nargs="*", help="candidates by name (default: all)")
    ap.add_argument("--bench-c", default=str(REPO / "build" / "bin" / "bench_c"))
    args = ap.parse_args()
    cfg = load(DEFAULT_CONFIG)
    starts = [list(s) for s in cfg.scenario.starts]
    names = ["generated (baseline)"] + [n for n in CANDIDATES if n != "generated (baseline)"
                                        and (not args.only or n in args.only)]
    print("| candidate | controller | iterations/step | most in one solve | fallbacks | steps | "
          "max abs(u - u_baseline) | median ms |")
    print("|---|---|---:|---:|---:|---:|---:|---:|")
    with tempfile.TemporaryDirectory() as tmp:
        for name in names:
            create, warm = CANDIDATES[name]
            for controller in CONTROLLERS:
                path = Path(tmp) / f"{controller}-{len(create)}-{len(warm)}-{abs(hash(name))}.bin"
                r = fly(args.bench_c, cfg.variant(controller), list(cfg.scenario.target), starts, create, warm, path)
                u = np.fromfile(path).reshape(-1, 3)
                base_path = Path(tmp) / f"{controller}-baseline.bin"
                if name == "generated (baseline)":
                    path.rename(base_path)
                    du = "0"
                else:
                    base = np.fromfile(base_path).reshape(-1, 3)
                    du = (f"{float(np.max(np.abs(u - base))):.1e}" if len(u) == len(base)
                          else f"{len(u)} vs {len(base)} steps")
                print(f"| {name} | {controller} | {float(r['iterations']):.2f} | {r['max_iterations']} | "
                      f"{r['fallbacks']} | {r['steps']} | {du} | {float(r['median_ms']):.3f} |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
