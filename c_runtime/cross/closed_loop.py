"""The firmware example's closed loop, native and aarch64 (under qemu-aarch64), step by step.

    .venv/bin/python c_runtime/cross/closed_loop.py [build/aarch64]

prints, per variant and start, the steps, the median and largest solve time natively and under qemu
(the median ratio: the emulation slowdown) and max |u_aarch64 - u_native| along the loop, then the
aarch64 flights again with the config's 50 ms budget: how many solves overran it (docs/onboard.md).
tests/test_aarch64.py runs the same flights and checks them. Needs `make build` and `make cross ARCH=aarch64`."""
from __future__ import annotations

import csv
import io
import os
import statistics
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
NATIVE_EXAMPLE = ROOT / "build" / "bin" / "firmware_point_stabilisation"
# CPU budget per solve for the comparison: out of reach of both (every step solved to Ipopt's tol),
# so the two loops differ by floating point alone, not by where a budget cut a solve.
BUDGET_S = 10.0
# The paper's S1 and two more of configs/paper.toml's starts (below and away from the target).
STARTS = ((2.0, 1.0, 2.0), (-1.0, -1.0, 0.2), (3.0, 0.0, 1.0))
VARIANTS = ("proposed", "terminal")


@dataclass(frozen=True)
class Flight:
    """One run of the example: its exit code and, per step, the input, solve time and status."""
    returncode: int
    inputs: list[tuple[float, float, float]]
    solve_times_s: list[float]
    statuses: list[str]


def qemu_command(build: Path) -> list[str]:
    """How the host runs an aarch64 binary: qemu-aarch64 with the sysroot as the loader prefix."""
    return ["env", f"QEMU_LD_PREFIX={build.resolve() / 'sysroot'}", "qemu-aarch64"]


def fly(command: list[str], variant: str, start: tuple[float, float, float], budget_s: float = BUDGET_S) -> Flight:
    """Run the example (command: its path, after qemu's prefix for the aarch64 build)."""
    env = {**os.environ, "QN_MAX_CPU_TIME": repr(budget_s)}
    out = subprocess.run([*command, variant, *map(repr, start)], capture_output=True, text=True, env=env,
                         timeout=900)
    rows = list(csv.DictReader(io.StringIO(out.stdout)))
    return Flight(out.returncode, [(float(r["u1"]), float(r["u2"]), float(r["u3"])) for r in rows],
                  [float(r["solve_time_s"]) for r in rows], [r["status"] for r in rows])


def max_input_difference(a: Flight, b: Flight) -> float:
    """max over the steps both flew and the three inputs of |u_a - u_b|."""
    return max(abs(x - y) for ua, ub in zip(a.inputs, b.inputs) for x, y in zip(ua, ub))


def main(argv: list[str]) -> int:
    build = Path(argv[1]) if len(argv) > 1 else ROOT / "build" / "aarch64"
    target = build / "bin" / "firmware_point_stabilisation"
    for exe in (NATIVE_EXAMPLE, target):
        if not exe.exists():
            print(f"closed_loop.py: {exe} is missing (make build; make cross ARCH=aarch64)", file=sys.stderr)
            return 2
    qemu = [*qemu_command(build), str(target)]
    print(f"budget {BUDGET_S} s per solve; solve times in ms (wall), median / largest")
    print("variant  start             steps nat/a64   native        qemu          slowdown  max|du|")
    for variant in VARIANTS:
        for start in STARTS:
            native, emulated = fly([str(NATIVE_EXAMPLE)], variant, start), fly(qemu, variant, start)
            tn, tq = statistics.median(native.solve_times_s), statistics.median(emulated.solve_times_s)
            print(f"{variant:8} {str(start):17} {len(native.inputs):4}/{len(emulated.inputs):<4}  "
                  f"{tn * 1e3:5.2f} / {max(native.solve_times_s) * 1e3:5.1f}  "
                  f"{tq * 1e3:5.2f} / {max(emulated.solve_times_s) * 1e3:6.1f}  "
                  f"{tq / tn:6.1f}x  {max_input_difference(native, emulated):.1e}")
    print("\nqemu-aarch64 with the config's 0.05 s budget: steps, solves that overran it, converged")
    for variant in VARIANTS:
        for start in STARTS:
            f = fly(qemu, variant, start, 0.05)
            overran = sum(s == "fallback_cpu_time" for s in f.statuses)
            print(f"{variant:8} {str(start):17} {len(f.statuses):4}  {overran:4}  {f.returncode == 0}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
