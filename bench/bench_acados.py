"""acados beside the C rows of `make bench`: the paper OCP (proposed cost) flown by acados SQP and
SQP-RTI from the given starts, with ../shared/acados_bench/bench.py's solvers and closed loop.

Runs under acados' own Python (its venv has acados_template and CasADi 3.7; quadnmpc is not
importable there), called by bench_solve.py:

    ACADOS_VENV/bin/python bench/bench_acados.py ACADOS_BENCH_DIR OUT.json x1 y1 z1 [x2 y2 z2 ...]

Writes one JSON object to OUT.json: per solver the steps of each flight, the wall time of every
solve (s) and its SQP iterations, pooled over the starts, and the solves whose status was not 0.
(acados' code generation and build talk on stdout, hence the file.)
"""
import json
import sys


def main() -> int:
    bench_dir, out_json, numbers = sys.argv[1], sys.argv[2], [float(v) for v in sys.argv[3:]]
    starts = [numbers[i:i + 3] for i in range(0, len(numbers), 3)]
    sys.path.insert(0, bench_dir)
    import numpy as np
    import bench as acados_bench  # re-executes this script once with acados' library path set
    out = {}
    for nlp in ("SQP", "SQP_RTI"):
        solver = acados_bench.make_solver(nlp, "FULL", "GN", 1e-8, f"quadnmpc_bench_{nlp.lower()}")
        times, iterations, bad, steps = [], [], 0, []
        for start in starts:
            r = acados_bench.fly(solver, np.concatenate([start, np.zeros(5)]), 30.0, True)
            times += r["t_wall"].tolist()
            iterations += r["iters"].tolist()
            bad += int(np.sum(r["status"] != 0))
            steps.append(r["steps"])
        out[nlp] = {"steps": steps, "times": times, "iterations": iterations, "nonzero_status": bad}
    with open(out_json, "w") as f:
        json.dump(out, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
