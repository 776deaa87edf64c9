"""Tracking: the reference curves, and a short tracking run with a time-varying x_ref."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from quadnmpc.cli import main
from quadnmpc.cli.log_report import summary
from quadnmpc.flight.track import HEIGHT, SHAPES, Curve

TIMES = np.linspace(0.0, 7.3, 41)


def test_circle_has_its_radius_period_and_height():
    c = Curve("circle", 1.5, 8.0)
    for t in TIMES:
        p = c.position(t)
        assert math.isclose(np.hypot(p[0], p[1]), 1.5) and p[2] == HEIGHT
        np.testing.assert_allclose(c.position(t + c.period), p, atol=1e-12)
        assert math.isclose(np.linalg.norm(c.velocity(t)), 1.5 * 2 * math.pi / 8.0)


def test_eight_spans_its_width_and_crosses_at_the_origin():
    e = Curve("eight", 2.0, 6.0)
    p = np.array([e.position(t) for t in np.linspace(0.0, e.period, 2001)])
    assert p[:, 0].max() == pytest.approx(2.0, rel=1e-5) and p[:, 1].max() == pytest.approx(1.0, rel=1e-5)
    np.testing.assert_allclose(e.position(0.0), [0, 0, HEIGHT], atol=1e-12)
    np.testing.assert_allclose(e.position(e.period / 2), [0, 0, HEIGHT], atol=1e-12)


@pytest.mark.parametrize("shape", SHAPES)
def test_velocity_is_the_derivative_of_position(shape):
    c, h = Curve(shape, 1.2, 5.0), 1e-6
    for t in TIMES:
        fd = (c.position(t + h) - c.position(t - h)) / (2 * h)
        np.testing.assert_allclose(c.velocity(t), fd, atol=1e-7)
        x = c.reference(t)
        np.testing.assert_array_equal(x[3:6], c.velocity(t))
        assert x.shape == (8,) and not x[6:].any()


@pytest.mark.parametrize("shape,radius,period", [("square", 1.0, 1.0), ("circle", 0.0, 1.0), ("eight", 1.0, -2.0),
                                                 ("circle", math.nan, 1.0)])
def test_bad_curves_are_refused(shape, radius, period):
    with pytest.raises(ValueError):
        Curve(shape, radius, period)


def test_short_tracking_run_stays_close(tmp_path, capsys):
    """Two 3 s laps of a 10 cm eight: the error after the settling lap stays within 1 cm."""
    log = tmp_path / "eight.mcap"
    assert main(["track", "--shape", "eight", "--radius", "0.1", "--period", "3", "--laps", "2",
                 "--backend", "casadi", "--controller", "proposed", "--log", str(log), "--json"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["steps"] == 120 and out["fallbacks"] == 0
    assert out["rms_settled_mm"] <= out["max_settled_mm"] < 10.0
    s = summary(log)
    assert s["steps"] == 120 and s["rms_mm"] == out["rms_mm"]


def test_one_lap_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main(["track", "--laps", "1", "--backend", "casadi"])
    assert e.value.code == 2 and "--laps" in capsys.readouterr().err


def test_the_observer_takes_the_offset_out_of_tracking(tmp_path, capsys):
    """`track --observer on|off` on the RK4 plant under a constant disturbance: the JSON says which,
    carries the last estimate, and with the observer the error after the settling lap is a fraction."""
    from conftest import ensure_built
    ensure_built()
    out = {}
    for mode in ("off", "on"):
        assert main(["track", "--shape", "circle", "--radius", "0.5", "--period", "4", "--laps", "2",
                     "--controller", "terminal", "--plant", "rk4", "--disturbance", "0.3", "-0.2", "0.1",
                     "--observer", mode, "--log", str(tmp_path / f"{mode}.mcap"), "--json"]) == 0
        out[mode] = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
        assert out[mode]["observer"] == mode and out[mode]["fallbacks"] == 0
    assert out["off"]["disturbance"] == [0.0, 0.0, 0.0]
    np.testing.assert_allclose(out["on"]["disturbance"], [0.3, -0.2, 0.1], atol=0.05)
    assert out["on"]["rms_settled_mm"] < 0.5 * out["off"]["rms_settled_mm"], out
