import numpy as np

from quadnmpc.codegen import model, ocp


def test_terminal_weight_solves_the_dare(cfg):
    T = ocp.terminal_weight(cfg)
    x, u = np.zeros(8), model.hover_input(cfg.airframe)
    import casadi as ca
    xs, us = ca.SX.sym("x", 8), ca.SX.sym("u", 3)
    f = model.euler_step(xs, us, cfg.airframe, cfg.delta)
    A = np.array(ca.Function("A", [xs, us], [ca.jacobian(f, xs)])(x, u))
    B = np.array(ca.Function("B", [xs, us], [ca.jacobian(f, us)])(x, u))
    Q, R = np.diag(cfg.Q), np.diag(cfg.R)
    residual = A.T @ T @ A - T - A.T @ T @ B @ np.linalg.solve(R + B.T @ T @ B, B.T @ T @ A) + Q
    assert np.max(np.abs(residual)) < 1e-8 * np.max(np.abs(T))
    assert np.all(np.linalg.eigvalsh((T + T.T) / 2) > 0)


def test_bounds_on_inputs_everywhere_and_angles_after_the_first_node(cfg):
    problem = ocp.build(cfg, "proposed")
    lay = problem.layout
    assert lay.n_w == cfg.horizon * 11 + 8
    assert np.all(np.isinf(problem.lbw[lay.x(0)]))
    for k in range(cfg.horizon):
        np.testing.assert_allclose(problem.lbw[lay.u(k)], cfg.bounds.u_min)
        np.testing.assert_allclose(problem.ubw[lay.u(k)], cfg.bounds.u_max)
    for k in range(1, cfg.horizon + 1):
        np.testing.assert_allclose(problem.ubw[lay.x(k)][6:8], np.radians([60, 60]))
        assert np.all(np.isinf(problem.ubw[lay.x(k)][:6]))


def test_cost_of_resting_at_the_reference_is_zero_only_for_the_right_input_reference(cfg, x_ref):
    import casadi as ca
    for controller in ("proposed", "terminal"):
        problem = ocp.build(cfg, controller)
        tr = problem.transcription
        f = ca.Function("J", [tr.w, tr.p], [tr.cost])
        w = problem.initial_guess(x_ref)
        assert float(f(w, problem.parameters(x_ref, x_ref))) == 0.0
    # At a tilt the proposed cost asks for u~(x), the baseline for hover: they disagree.
    tilted = x_ref.copy()
    tilted[6] = 0.1
    u_tilde = np.array(model.input_reference(tilted, cfg.airframe)).ravel()
    assert not np.allclose(u_tilde, model.hover_input(cfg.airframe))


def test_warm_start_shift_advances_one_stage(cfg):
    lay = ocp.build(cfg, "proposed").layout
    w = np.arange(lay.n_w, dtype=float)
    s = lay.shift_primal(w)
    for k in range(cfg.horizon - 1):
        np.testing.assert_array_equal(s[lay.x(k)], w[lay.x(k + 1)])
        np.testing.assert_array_equal(s[lay.u(k)], w[lay.u(k + 1)])
    np.testing.assert_array_equal(s[lay.x(cfg.horizon - 1)], w[lay.x(cfg.horizon)])
    np.testing.assert_array_equal(s[lay.x(cfg.horizon)], w[lay.x(cfg.horizon)])
    np.testing.assert_array_equal(s[lay.u(cfg.horizon - 1)], w[lay.u(cfg.horizon - 1)])
