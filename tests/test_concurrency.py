"""Concurrent controllers (issue 6, item 5): solvers of different variants and configs in one process,
each in its own Python thread, each flying a closed loop through the bindings, give exactly (bit for
bit) the results they give alone.

The bindings release the GIL during a solve and serialize the calls that enter Ipopt with one lock
(Debian's MUMPS is not reentrant: two IpoptSolve at once crash, see docs/reliability.md); the plant
step (qn_eval_dynamics) and all Python work run in parallel. The C side of the same property is
c_runtime/tests/test_threads.c (`make ctest-threads`, also under ASan in `make sanitize`).

The CPU budget is set out of reach: a budget that bites makes a result depend on how much CPU
time the solve happened to use, alone or not (the runtime counts it on the calling thread's clock;
Ipopt 3.11's own max_cpu_time would count every thread of the process).
"""
from __future__ import annotations

import threading

import numpy as np
import pytest

from quadnmpc.codegen.config import load
from conftest import REPO
from conftest import ensure_built

STEPS = 30
BAD_STEP = 12  # a NaN measurement at this step: the fallback path runs concurrently too
# (config, controller, start)
FLIGHTS = [("paper", "proposed", (2.0, 1.0, 2.0)), ("paper", "terminal", (-2.0, 1.5, 0.5)),
           ("delta_0_1", "proposed", (1.5, -2.0, 3.0))]


@pytest.fixture(scope="module")
def controllers():
    ensure_built()
    from quadnmpc.pybind.controller import CController
    cfgs = {name: load(REPO / "configs" / f"{name}.toml") for name in {f[0] for f in FLIGHTS}}
    return lambda i: CController(cfgs[FLIGHTS[i][0]], FLIGHTS[i][1], max_cpu_time=30.0)


def fly(make, i: int, out: dict, barrier: threading.Barrier | None = None, key=None) -> None:
    """Flight i of FLIGHTS, a closed loop on the generated Euler model; records everything a solve
    returns into out[key] (default i)."""
    key = i if key is None else key
    try:
        c = make(i)
        x_ref = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
        x = np.zeros(8)
        x[:3] = FLIGHTS[i][2]
        if barrier is not None:
            barrier.wait(timeout=60)
        rec = []
        for k in range(STEPS):
            meas = x.copy()
            if k == BAD_STEP:
                meas[5] = np.nan
            s = c.solve(meas, x_ref)
            rec.append((s.status, s.iterations, s.u.tobytes(), np.float64(s.value_function).tobytes(),
                        s.states.tobytes(), s.inputs.tobytes()))
            x = c.dynamics(x, s.u)
        out[key] = rec
    except BaseException as e:  # noqa: BLE001 - reported by the main thread
        out[key] = e
        if barrier is not None:
            barrier.abort()


def test_threads_give_the_results_of_running_alone(controllers):
    alone: dict = {}
    for i in range(len(FLIGHTS)):
        fly(controllers, i, alone)
        assert not isinstance(alone[i], BaseException), alone[i]
    statuses = {i: [r[0] for r in alone[i]] for i in alone}
    for i, st in statuses.items():
        assert st[BAD_STEP] == "bad_input" and st.count("ok") == STEPS - 1, (FLIGHTS[i], st)
    assert len({rec[5][2] for rec in alone.values()}) == len(FLIGHTS)  # different flights
    for _ in range(2):
        together: dict = {}
        barrier = threading.Barrier(len(FLIGHTS))
        threads = [threading.Thread(target=fly, args=(controllers, i, together, barrier)) for i in range(len(FLIGHTS))]
        for t in threads:
            t.start()
        for t in threads:
            t.join(timeout=300)
        assert not any(t.is_alive() for t in threads)
        for i in range(len(FLIGHTS)):
            assert not isinstance(together[i], BaseException), together[i]
            assert together[i] == alone[i], f"{FLIGHTS[i]} differs when flown next to the others"


def test_many_threads_on_one_variant_share_nothing(controllers):
    """Four solvers of the same variant from four threads: each equals the flight alone (nothing in
    the library or the bindings is shared between solvers of one variant either)."""
    alone: dict = {}
    fly(controllers, 0, alone)
    together: dict = {}
    barrier = threading.Barrier(4)
    threads = [threading.Thread(target=fly, args=(controllers, 0, together, barrier, j)) for j in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(timeout=300)
    assert not any(t.is_alive() for t in threads)
    for j in range(4):
        assert not isinstance(together[j], BaseException), together[j]
        assert together[j] == alone[0]
