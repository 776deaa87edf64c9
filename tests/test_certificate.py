import math

import pytest

from quadnmpc.codegen import certificate as cert


def closed_form_rho1(k: int, lam: int, sigma: float, delta: float) -> float:
    """(25)."""
    return (k * lam**2 - (k**2 - k) * lam + (k**3 / 3 - k**2 / 2 + k / 6) + sigma / delta**2 * k) / lam**2


@pytest.mark.parametrize("lam,sigma,delta", [(20, 0.0025, 0.05), (7, 0.01, 0.1), (50, 3e-4, 0.01)])
def test_growth_bound_matches_closed_form_for_rho_1(lam, sigma, delta):
    n = lam  # (25) is the sum over the maneuver
    gamma = cert.growth_bound(n, delta, sigma, lam, 1)
    for k in range(1, n + 1):
        assert gamma[k - 1] == pytest.approx(closed_form_rho1(k, lam, sigma, delta), rel=1e-12)


def test_growth_bound_by_hand_for_rho_2():
    # lambda = 3, rho = 2, sigma = delta^2: c_j = ((9 - j^2)/9)^2 + (1/9) (C(2,0) + C(2,1))^2 = ((9 - j^2)/9)^2 + 1
    c = [1 + 1, (8 / 9) ** 2 + 1, (5 / 9) ** 2 + 1]
    gamma = cert.growth_bound(3, 0.1, 0.01, 3, 2)
    assert gamma == pytest.approx([c[0], c[0] + c[1], sum(c)], rel=1e-12)


def test_growth_bound_stays_flat_once_the_maneuver_is_over():
    gamma = cert.growth_bound(12, 0.05, 0.0025, 5, 1)
    assert gamma[4:] == pytest.approx([gamma[4]] * 8)
    assert all(b > a for a, b in zip(gamma[:5], gamma[1:5]))


def test_performance_index_matches_equation_8():
    gamma = [1.5, 2.0, 2.5, 3.0]
    num = (gamma[-1] - 1) * math.prod(g - 1 for g in gamma[1:])
    den = math.prod(gamma[1:]) - math.prod(g - 1 for g in gamma[1:])
    assert cert.performance_index(gamma) == pytest.approx(1 - num / den, rel=1e-12)


def test_paper_claim_alpha_in_0_1_for_lambda_ge_N_and_sigma_delta_squared():
    for delta in (0.01, 0.05, 0.1, 1.0):
        for n in (4, 10, 20):
            alpha = cert.performance_index(cert.growth_bound(n, delta, delta**2, n, 1))
            assert 0 <= alpha < 1


def test_stabilizing_horizon_above_4():
    # rho = 2 makes the maneuver slower to start, the growth bound larger: N = 4 is not enough.
    n = cert.stabilizing_horizon(0.05, 0.0025, 20, 2)
    assert n is not None and n > 4
    assert cert.performance_index(cert.growth_bound(n, 0.05, 0.0025, 20, 2)) > 0
    assert cert.performance_index(cert.growth_bound(n - 1, 0.05, 0.0025, 20, 2)) <= 0


def test_paper_setting_certificate(cfg):
    c = cert.certify(cfg)
    assert c.weights_ok and c.stabilizing_horizon == 4 and 0 < c.alpha_N < 1
    assert c.weight_limits["r1"] == pytest.approx(cfg.certificate.sigma * cfg.Q[5] / 16)
    assert len(c.gamma) == cfg.horizon


def test_weight_condition_names_the_violated_weight(cfg):
    heavy = cfg.replace(R=(1.0, 50.0, 50.0))  # Kamel et al.'s r_thrust, r_roll, r_pitch
    c = cert.certify(heavy)
    assert not c.weights_ok and not c.stable
    assert all(r > c.weight_limits[k] for r, k in zip(heavy.R, ("r1", "r2", "r3")))


def test_the_certificate_study_names_the_q_it_was_given() -> None:
    """`paper --study certificate --config F` labels F's Q by F's name, not as Kamel et al.'s."""
    from quadnmpc.codegen.config import DEFAULT_CONFIG, load
    from quadnmpc.studies.certificate_study import certificates
    paper = load(DEFAULT_CONFIG)
    assert {r["Q"] for r in certificates(paper)[0]} == {"Kamel", "unit"}
    mine = paper.replace(name="mine", Q=(60.0, 60.0, 100.0, 60.0, 60.0, 80.0, 10.0, 10.0))
    assert {r["Q"] for r in certificates(mine)[0]} == {"mine's", "unit"}
