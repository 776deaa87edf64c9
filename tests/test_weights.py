"""Weights at run time (qn_set_weights): the runtime's Riccati equation against scipy's, closed
loops retuned in flight against the casadi reference built with the same weights, and refusals
that keep the weights in effect."""
from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

from quadnmpc.codegen.certificate import WEIGHT_LIMIT_ROWS, weight_limit_gains, weight_refusal
from quadnmpc.codegen.config import CONTROLLERS
from quadnmpc.codegen.ocp import hover_linearisation
from quadnmpc.codegen.reference import CasadiController
from conftest import ensure_built

ensure_built()


def weights_within_16(cfg, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random positive weights that meet the weight condition (16)."""
    q = np.array(cfg.Q) * rng.uniform(0.25, 4.0, size=8)
    gains = weight_limit_gains(cfg, cfg.certificate.sigma)
    r = np.array([g * q[row] for g, row in zip(gains, WEIGHT_LIMIT_ROWS)]) * rng.uniform(0.05, 0.95, size=3)
    return q, r


@pytest.mark.parametrize("seed", range(4))
def test_terminal_weight_is_scipys_dare(cfg, seed) -> None:
    from quadnmpc.pybind.controller import CController
    q, r = weights_within_16(cfg, np.random.default_rng(seed))
    c = CController(cfg, "terminal")
    c.set_weights(q, r)
    A, B = hover_linearisation(cfg)
    T = scipy.linalg.solve_discrete_are(A, B, np.diag(q), np.diag(r))
    assert np.max(np.abs(c.terminal_weight - T)) <= 1e-9 * np.max(np.abs(T))
    np.testing.assert_array_equal(c.weights[0], q)
    np.testing.assert_array_equal(c.weights[1], r)


@pytest.mark.parametrize("controller", CONTROLLERS)
def test_retuned_closed_loop_is_the_reference_with_those_weights(cfg, controller) -> None:
    """Fly 2 s with the generated weights, retune, fly 3 s more: the casadi backend built with the
    new weights from the start of the retuned leg gives the same inputs."""
    from quadnmpc.pybind.controller import CController
    q, r = weights_within_16(cfg, np.random.default_rng(7))
    c = CController(cfg, controller)
    xr = np.concatenate([cfg.scenario.target, np.zeros(5)])
    x = np.concatenate([cfg.scenario.starts[0], np.zeros(5)])
    for _ in range(int(round(2.0 / cfg.delta))):
        x = c.dynamics(x, c.solve(x, xr).u)
    c.set_weights(q, r)
    c.reset()  # both legs start cold from the same state, so the plans are comparable from step one
    ref = CasadiController(cfg.replace(Q=tuple(q), R=tuple(r)), controller)
    x_c = x_ref = x
    for k in range(int(round(3.0 / cfg.delta))):
        a, b = c.solve(x_c, xr), ref.solve(x_ref, xr)
        assert a.status == b.status == "ok", k
        np.testing.assert_allclose(a.u, b.u, rtol=0, atol=1e-6, err_msg=str(k))
        x_c, x_ref = c.dynamics(x_c, a.u), c.dynamics(x_ref, b.u)


def test_refused_weights_change_nothing(cfg) -> None:
    from quadnmpc.pybind.controller import CController, CSolverError
    c = CController(cfg, "proposed")
    q0, r0 = c.weights
    gains = weight_limit_gains(cfg, cfg.certificate.sigma)
    too_heavy = r0.copy()
    too_heavy[2] = 1.001 * gains[2] * q0[WEIGHT_LIMIT_ROWS[2]]  # just outside (16)
    cases = (((q0, too_heavy), f"r3 = {too_heavy[2]:g} exceeds its limit {gains[2] * q0[7]:g} of the weight "
                                f"condition (16) ({gains[2]:g} q8)"),
             ((np.where(np.arange(8) == 3, np.nan, q0), r0), "q4 = nan must be finite and > 0"),
             ((q0, -r0), f"r1 = {-r0[0]:g} must be finite and > 0"))
    for (q, r), line in cases:
        with pytest.raises(CSolverError) as e:
            c.set_weights(q, r)
        assert str(e.value) == f"qn_set_weights(paper_proposed): {line}"  # the weight, its value, its limit
        assert weight_refusal(cfg, "proposed", q, r) == line  # the Python side says the same
        np.testing.assert_array_equal(c.weights[0], q0)
        np.testing.assert_array_equal(c.weights[1], r0)
    assert weight_refusal(cfg, "terminal", q0, too_heavy) is None
    CController(cfg, "terminal").set_weights(q0, too_heavy)  # (16) is the proposed controller's
