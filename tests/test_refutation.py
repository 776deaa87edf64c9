"""The growth bound (25) refuted without weights: from rest under (11) p_1 = p_0, and for a
horizontal offset also p_2 = p_0, so V_2 >= 2 l*(x0) and V_3 >= 3 l*(x0) for every Q, R, delta,
while (25) gives gamma_2 < 2 and gamma_3 < 3; and the paper's inputs (20)-(22) are hover at rest,
which gives gamma_k = k and alpha_N = 0."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quadnmpc.flight.closed_loop import hover_reference
from quadnmpc.codegen import certificate as cert
from quadnmpc.codegen import maneuver, riccati
from quadnmpc.codegen.model import euler_step
from quadnmpc.codegen.reference import CasadiController

X_REF = hover_reference([0.0, 0.0, 1.0])
weights = st.tuples(st.lists(st.floats(0.1, 100.0), min_size=8, max_size=8),
                    st.lists(st.floats(0.0, 10.0), min_size=3, max_size=3), st.floats(0.01, 0.2))
horizontal = st.tuples(st.floats(-2.0, 2.0), st.floats(-2.0, 2.0)).filter(lambda p: np.hypot(*p) > 1e-3)


def at_rest(offset: tuple[float, float, float]) -> np.ndarray:
    x0 = X_REF.copy()
    x0[:3] += offset
    return x0


def l_star(cfg, x0: np.ndarray) -> float:
    """min_u l(x0, u) = ||x0 - x_r||^2_Q (u = u~(x0) zeroes the input term)."""
    dx = x0 - X_REF
    return float(dx @ (np.array(cfg.Q) * dx))


def value(cfg, horizon: int, x0: np.ndarray) -> float:
    """V_horizon(x0) of the nonlinear proposed OCP with its bounds, by Ipopt."""
    sol = CasadiController(cfg.replace(horizon=horizon), "proposed").solve(x0, X_REF)
    assert sol.status in ("ok", "acceptable"), sol.ipopt_status
    return sol.value_function


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(w=weights, p=horizontal)
def test_V2_and_V3_at_least_2_and_3_l_star_for_every_weight(cfg, w, p):
    Q, R, delta = w
    c = cfg.replace(Q=tuple(Q), R=tuple(R), delta=delta)
    x0 = at_rest((p[0], p[1], 0.0))
    ls = l_star(c, x0)
    assert value(c, 2, x0) >= 2 * ls * (1 - 1e-7)
    assert value(c, 3, x0) >= 3 * ls * (1 - 1e-7)


@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(w=weights, dz=st.floats(-1.0, 1.0).filter(lambda z: abs(z) > 1e-3))
def test_V2_at_least_2_l_star_for_a_vertical_offset(cfg, w, dz):
    Q, R, delta = w
    c = cfg.replace(Q=tuple(Q), R=tuple(R), delta=delta)
    x0 = at_rest((0.0, 0.0, dz))
    assert value(c, 2, x0) >= 2 * l_star(c, x0) * (1 - 1e-7)


def test_from_rest_the_position_does_not_move_for_two_steps(cfg):
    """Under (11), whatever the input: p_1 = p_0, and horizontally p_2 = p_0."""
    x0 = at_rest((1.0, -0.5, 0.3))
    rng = np.random.default_rng(0)
    for _ in range(20):
        u0, u1 = rng.uniform([5, -0.2, -0.2], [15, 0.2, 0.2], size=(2, 3))
        x1 = np.array(euler_step(x0, u0, cfg.airframe, cfg.delta)).ravel()
        x2 = np.array(euler_step(x1, u1, cfg.airframe, cfg.delta)).ravel()
        assert np.array_equal(x1[:3], x0[:3]) and np.array_equal(x2[:2], x0[:2])
        assert x2[2] != x0[2]  # vertically it does move at step 2: the statement is horizontal


@given(lam=st.integers(2, 500), delta=st.floats(0.001, 1.0))
def test_paper_growth_bound_is_below_2_and_3(lam, delta):
    """(25) with the paper's sigma = delta^2, any lambda >= 2 (the claim needs lambda >= N >= 4)."""
    gamma = cert.growth_bound(3, delta, delta**2, lam, 1)
    assert gamma[1] < 2 and gamma[2] < 3


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(w=weights)
def test_riccati_growth_is_at_least_2_and_3(cfg, w):
    Q, R, delta = w
    gamma = riccati.growth(cfg.replace(Q=tuple(Q), R=tuple(R), delta=delta), 3)
    assert gamma[0] == pytest.approx(1.0, rel=1e-9)  # V_1 = l*
    assert gamma[1] >= 2 * (1 - 1e-9) and gamma[2] >= 3 * (1 - 1e-9)


@pytest.mark.parametrize("offset", [(2.0, 1.0, 2.0), (0.01, 0.0, 0.0), (0.0, 0.0, -0.5)])
def test_paper_inputs_at_rest_are_hover_and_give_gamma_k_equal_k(cfg, offset):
    x0 = at_rest(offset)
    for j in range(cfg.certificate.lambda_):
        assert np.array_equal(maneuver.maneuver_input(cfg, x0, X_REF, j), [cfg.airframe.g, 0.0, 0.0])
    gamma, states = maneuver.flown_growth(cfg, x0, X_REF, cfg.horizon)
    assert np.array_equal(states, np.broadcast_to(x0, states.shape))  # the vehicle never moves
    assert gamma == pytest.approx(list(range(1, cfg.horizon + 1)), rel=1e-12)
    assert cert.performance_index(gamma) == pytest.approx(0.0, abs=1e-12)


def test_the_maneuver_is_not_a_trajectory_of_the_model(cfg):
    """(18) moves the position at step 1 from rest; (11) with the inputs (20)-(22) does not."""
    x0 = at_rest((2.0, 1.0, 2.0))
    x1_maneuver = maneuver.maneuver_state(x0, X_REF, 1, cfg.certificate.lambda_, cfg.certificate.rho)
    _, states = maneuver.flown_growth(cfg, x0, X_REF, 1)
    assert np.linalg.norm(x1_maneuver[:3] - x0[:3]) > 0.1
    assert np.array_equal(states[1][:3], x0[:3])
