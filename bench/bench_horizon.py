"""`make bench-horizon`: time per step against the horizon N, from C alone (bench_c), every KKT solver.

The paper setting with N = 10, 20, 40, 80 (configs written from configs/paper.toml into
build/bench-horizon/configs/, generated into build/bench-horizon/generated/ and linked into
build/bench-horizon/bench_c with the runtime's objects; the library and generated/ are untouched).
Each variant flies the six scenario starts of the paper setting, both controllers. A structure-aware
KKT solve is linear in N per iteration; the table shows how close the whole step is to that.
Not a test: nothing here asserts a speed.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

from quadnmpc.codegen.config import CONTROLLERS, DEFAULT_CONFIG, LINEAR_SOLVERS, load

REPO = Path(__file__).resolve().parent.parent  # the checkout this benchmark runs in

HORIZONS = (10, 20, 40, 80)


def prepare(out: Path, horizons: tuple[int, ...]) -> list[Path]:
    """One config per horizon, identical to the paper setting but for N; generated into out/generated."""
    text = DEFAULT_CONFIG.read_text()
    configs = []
    (out / "configs").mkdir(parents=True, exist_ok=True)
    for n in horizons:
        body, count = re.subn(r"(?m)^horizon = \d+", f"horizon = {n}", text)
        if count != 1:
            raise SystemExit(f"{DEFAULT_CONFIG}: no 'horizon = N' line to change")
        path = out / "configs" / f"horizon_{n}.toml"
        path.write_text(body)
        configs.append(path)
    subprocess.run([sys.executable, "-m", "quadnmpc", "codegen", "--out", str(out / "generated"),
                    *(a for c in configs for a in ("--config", str(c)))], check=True, stdout=subprocess.DEVNULL)
    subprocess.run(["make", "-C", str(REPO), "--no-print-directory", "-s", str(out / "bench_c")], check=True)
    return configs


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("out", nargs="?", default=str(REPO / "build" / "bench-horizon"))
    args = ap.parse_args()
    out = Path(args.out)
    configs = prepare(out, HORIZONS)
    print("| N | controller | KKT solver | steps | median ms | p99 ms | max ms | iterations/step | "
          "median ms/iteration | fallbacks |")
    print("|---:|---|---|---:|---:|---:|---:|---:|---:|---:|")
    for path in configs:
        cfg = load(path)
        for controller in CONTROLLERS:
            for solver in LINEAR_SOLVERS:
                argv = [str(out / "bench_c"), cfg.variant(controller), solver, *map(str, cfg.scenario.target),
                        *(str(v) for s in cfg.scenario.starts for v in s)]
                words = subprocess.run(argv, capture_output=True, text=True, check=True).stdout.split()
                r = dict(zip(words[::2], words[1::2]))
                per_iter = float(r["median_ms"]) / max(float(r["iterations"]), 1.0)
                print(f"| {cfg.horizon} | {controller} | {solver} | {r['steps']} | {float(r['median_ms']):.3f} | "
                      f"{float(r['p99_ms']):.3f} | {float(r['max_ms']):.3f} | {float(r['iterations']):.2f} | "
                      f"{per_iter:.3f} | {r['fallbacks']} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
