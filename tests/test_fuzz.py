"""Fuzzing the C library through the bindings (issue 6, item 2): random x0 and x_ref, from the hover
neighbourhood to extremes (angles near and beyond the bounds, 20 m/s, 1 km away, huge finite values,
denormals, NaN, Inf), single calls and sequences of calls on one solver.

Every call returns a documented status (codegen/solution.py), never crashes, and every returned
input is finite and inside the input set (12). Non-finite input is exactly `bad_input`. A failure
applies the plan's next input and the next solve starts warm from that walked plan; any sequence
replayed on a fresh solver gives the same results bit for bit, and after a reset a solve equals a
fresh solver's, so bad input cannot poison a solver. Seeded (derandomize), bounded in count, runs in
~30 s.
"""
from __future__ import annotations

import math
from collections import Counter

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadnmpc.codegen import solution
from quadnmpc.codegen.config import DEFAULT_CONFIG, NU, NX, load
from conftest import ensure_built

CONTROL_STATUSES = {solution.OK, solution.ACCEPTABLE, solution.FALLBACK_MAX_ITER, solution.FALLBACK_CPU_TIME,
                    solution.FALLBACK_SOLVER_FAILED, solution.BAD_INPUT}
FAILED = CONTROL_STATUSES - set(solution.SOLVED)
SEEDED = dict(derandomize=True, database=None, deadline=None, suppress_health_check=[HealthCheck.too_slow])
STATUSES: Counter[str] = Counter()  # over the whole file, printed with -s (docs/reliability.md)

DENORMALS = [5e-324, -5e-324, 2.2e-308, 1e-310]
SPECIALS = [0.0, -0.0, *DENORMALS, 1e300, -1e300]  # finite; NaN and Inf come from `broken`
NON_FINITE = [math.nan, math.inf, -math.inf]
DEG = math.pi / 180.0


def special_or(strategy: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    return st.one_of(strategy, strategy, strategy, st.sampled_from(SPECIALS))


# None (3 in 4 calls), or (which vector, which entry, NaN/Inf) to write into it
broken = st.one_of(st.none(), st.none(), st.none(), st.tuples(st.sampled_from(["x0", "x_ref"]),
                                                                st.integers(0, NX - 1), st.sampled_from(NON_FINITE)))


def apply(x0: np.ndarray, x_ref: np.ndarray, fault) -> tuple[np.ndarray, np.ndarray]:
    x0, x_ref = x0.copy(), x_ref.copy()
    if fault is not None:
        where, i, value = fault
        (x0 if where == "x0" else x_ref)[i] = value
    return x0, x_ref


def angle() -> st.SearchStrategy[float]:
    """Near the attitude bound (+-60 deg), the input bound (+-10 deg) and beyond (a half turn, more)."""
    edges = [s * d * DEG + e for s in (1, -1) for d in (10, 60) for e in (-1e-9, 0.0, 1e-9)]
    return special_or(st.one_of(st.floats(-0.2, 0.2), st.sampled_from(edges), st.floats(-4 * math.pi, 4 * math.pi),
                                st.sampled_from([s * d * DEG for s in (1, -1) for d in (61, 90, 180, 1000)])))


def state(hover_only: bool = False) -> st.SearchStrategy[np.ndarray]:
    if hover_only:  # the hover neighbourhood of the paper's target
        pos = st.floats(-3.0, 3.0)
        comps = [pos, pos, st.floats(0.0, 4.0)] + [st.floats(-1.0, 1.0)] * 3 + [st.floats(-0.2, 0.2)] * 2
    else:
        pos = special_or(st.one_of(st.floats(-3.0, 3.0), st.floats(-1000.0, 1000.0),
                                   st.sampled_from([1000.0, -1000.0, 1e6])))
        vel = special_or(st.one_of(st.floats(-2.0, 2.0), st.floats(-20.0, 20.0), st.sampled_from([20.0, -20.0])))
        comps = [pos] * 3 + [vel] * 3 + [angle()] * 2
    return st.tuples(*comps).map(lambda t: np.array(t, dtype=float))


@pytest.fixture(scope="module")
def cfg():
    ensure_built()
    return load(DEFAULT_CONFIG)


@pytest.fixture(scope="module")
def bounds(cfg):
    return np.array(cfg.bounds.u_min), np.array(cfg.bounds.u_max)


@pytest.fixture(scope="module")
def flight(cfg):
    """Both variants with the flight options (the config's 50 ms budget)."""
    from quadnmpc.pybind.controller import CController
    return {c: CController(cfg, c) for c in ("proposed", "terminal")}


@pytest.fixture(scope="module")
def untimed(cfg):
    """Budgets out of reach, in time and in iterations, so that results depend neither on the
    machine nor on where a long solve meets max_iter (a cold start from 1 m below the target at
    1 m/s takes the proposed OCP 150 Ipopt 3.11 iterations, past the config's 100)."""
    from quadnmpc.pybind.controller import CController
    return lambda controller="proposed": CController(cfg, controller, max_cpu_time=30.0, max_iter=3000)


@pytest.fixture(scope="module", autouse=True)
def report():
    yield
    print(f"\nfuzz statuses over {sum(STATUSES.values())} calls: {dict(sorted(STATUSES.items()))}")


def check(s: solution.Solution, x0: np.ndarray, x_ref: np.ndarray, bounds) -> None:
    """The properties of every call."""
    STATUSES[s.status] += 1
    lo, hi = bounds
    assert s.status in CONTROL_STATUSES, s.status
    assert s.u.shape == (NU,) and np.all(np.isfinite(s.u)), s.u
    assert np.all(s.u >= lo) and np.all(s.u <= hi), (s.u, lo, hi)
    finite_input = bool(np.all(np.isfinite(x0)) and np.all(np.isfinite(x_ref)))
    assert (s.status == solution.BAD_INPUT) == (not finite_input), (s.status, x0, x_ref)
    if s.status == solution.BAD_INPUT:
        assert s.iterations == 0 and s.ipopt_status == "not_called"
    if s.solved:
        assert math.isfinite(s.value_function) and s.value_function >= 0
        np.testing.assert_array_equal(s.inputs[0], s.u)
    else:
        assert math.isnan(s.value_function)
    assert s.states.shape == (len(s.inputs) + 1, NX)
    assert np.all(np.isfinite(s.inputs)) and np.all(np.isfinite(s.states))


@settings(max_examples=120, **SEEDED)
@given(x0=st.one_of(state(hover_only=True), state()), x_ref=st.one_of(state(hover_only=True), state()),
       fault=broken, controller=st.sampled_from(["proposed", "terminal"]))
def test_any_single_call_returns_a_documented_status_and_a_bounded_input(flight, bounds, x0, x_ref, fault,
                                                                          controller):
    c = flight[controller]
    c.reset()
    x0, x_ref = apply(x0, x_ref, fault)
    check(c.solve(x0, x_ref), x0, x_ref, bounds)


@settings(max_examples=30, **SEEDED)
@given(x0=state(), x_ref=state(), fault=broken)
def test_extremes_from_a_warm_solver(flight, bounds, x0, x_ref, fault):
    """A flying solver (a plan in memory) hit by one extreme or broken sample: the fallback walks the
    plan, so a failure applies the plan's next input."""
    c = flight["proposed"]
    c.reset()
    hover = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
    plan = c.solve(hover + 0.1, hover)
    check(plan, hover + 0.1, hover, bounds)
    x0, x_ref = apply(x0, x_ref, fault)
    s = c.solve(x0, x_ref)
    check(s, x0, x_ref, bounds)
    if plan.solved and s.status in FAILED:
        lo, hi = bounds
        np.testing.assert_array_equal(s.u, np.clip(plan.inputs[1], lo, hi))


CALL = st.one_of(
    st.tuples(st.just("good"), state(hover_only=True), state(hover_only=True)),
    st.tuples(st.just("extreme"), state(), state()),
    st.tuples(st.just("nan"), state(hover_only=True), st.sampled_from(["x0", "x_ref"]),
              st.integers(0, NX - 1), st.sampled_from(NON_FINITE)),
    st.tuples(st.just("reset")),
)


@settings(max_examples=25, **SEEDED)
@given(calls=st.lists(CALL, min_size=2, max_size=6), last=state(hover_only=True),
       controller=st.sampled_from(["proposed", "terminal"]))
def test_sequences_warm_bad_good(untimed, bounds, calls, last, controller):
    """Warm starts, bad input, extremes and resets in any order on one solver; then a bad input and a
    good one. Every failure applies the plan's next input (and the next solve starts from that walked
    plan); the sequence replayed on a fresh solver gives bit-identical results, so a solve depends on
    its inputs and its own solver's past only; after a reset the good solve is a fresh one's."""
    target = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
    steps: list[tuple[np.ndarray, np.ndarray] | None] = []  # None: a reset
    for call in calls:
        if call[0] == "reset":
            steps.append(None)
        elif call[0] == "nan":
            steps.append(apply(call[1], target, call[2:]))
        else:
            steps.append((call[1], call[2]))
    broken = last.copy()
    broken[0] = math.nan
    steps += [(broken, target), (last, target)]

    def fly(c):
        out, prev = [], None
        for step in steps:
            if step is None:
                c.reset()
                prev = None
                continue
            s = c.solve(*step)
            check(s, *step, bounds)
            if s.status in FAILED and prev is not None and prev.solved:
                lo, hi = bounds
                np.testing.assert_array_equal(s.u, np.clip(prev.inputs[1], lo, hi))
            out.append(s)
            prev = s
        return out

    c = untimed(controller)
    for a, b in zip(fly(c), fly(untimed(controller))):
        assert (a.status, a.iterations) == (b.status, b.iterations)
        np.testing.assert_array_equal(a.u, b.u)
    c.reset()
    s, fresh = c.solve(last, target), untimed(controller).solve(last, target)
    assert s.status == fresh.status and s.iterations == fresh.iterations
    np.testing.assert_array_equal(s.u, fresh.u)
    np.testing.assert_array_equal(s.states, fresh.states)


@settings(max_examples=20, **SEEDED)
@given(rows=st.lists(st.one_of(state(hover_only=True), state()), min_size=1, max_size=3), x0=state(),
       fault=broken, node=st.integers(0, 100))
def test_tracking_references(flight, bounds, rows, x0, fault, node):
    """One reference per node (qn_solve_tracking): a few distinct rows spread over the horizon, one
    entry of one node possibly NaN/Inf."""
    c = flight["terminal"]
    c.reset()
    n = c.horizon + 1
    x_ref = np.array([rows[k * len(rows) // n] for k in range(n)])
    if fault is not None:
        where, i, value = fault
        if where == "x0":
            x0 = x0.copy()
            x0[i] = value
        else:
            x_ref[node % n, i] = value
    s = c.solve(x0, x_ref)
    check(s, x0, x_ref, bounds)


OPTION_VALUES = dict(
    tol=st.sampled_from([1e-8, 1e-2, 0.0, -1.0, math.nan, math.inf, 5e-324, 1e300]),
    max_iter=st.sampled_from([0, 1, 3, 100, -1, 2**31 - 1]),
    max_cpu_time=st.sampled_from([0.05, 1e-9, 0.0, -1.0, math.nan, math.inf, 1e300, 5e-324]),
    print_level=st.sampled_from([0, 9, -1, 10, 12, 13, 99]),  # 10..12: Ipopt 3.11's restoration output crashes
)


@settings(max_examples=30, **SEEDED)
@given(opts=st.fixed_dictionaries({}, optional=OPTION_VALUES), x0=state(hover_only=True))
def test_options_out_of_range_are_refused_and_change_nothing(untimed, bounds, opts, x0):
    """qn_set_options with any mix of valid and invalid values: refused as a whole (bad_options,
    the previous options stay), or accepted; the solve after it returns a documented status."""
    from quadnmpc.pybind.controller import CSolverError
    c = untimed("proposed")
    before = c.options
    valid = (math.isfinite(opts.get("tol", 1.0)) and opts.get("tol", 1.0) > 0 and opts.get("max_iter", 0) >= 0
             and math.isfinite(opts.get("max_cpu_time", 1.0)) and opts.get("max_cpu_time", 1.0) > 0
             and 0 <= opts.get("print_level", 0) <= 9)
    if valid:
        c.set_options(**opts)
        assert all(getattr(c.options, k) == v for k, v in opts.items())
    else:
        with pytest.raises(CSolverError, match="bad_options"):
            c.set_options(**opts)
        assert c.options == before
    target = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
    s = c.solve(x0, target)
    check(s, x0, target, bounds)
    if valid and opts.get("max_iter") == 0:
        assert s.status == solution.FALLBACK_MAX_ITER
