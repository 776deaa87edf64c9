"""`quadnmpc paper`: a reduced Table I whose numbers are those of its MCAP logs, the delta configs,
the output folder's errors and the refresh of docs/results.md."""
from __future__ import annotations

import csv
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from quadnmpc.studies import lookahead, paper
from quadnmpc.cli import main
from quadnmpc.flight.closed_loop import stage_cost
from quadnmpc.codegen.certificate import certify, decrease_alpha, weight_limits
from quadnmpc.codegen.config import CONTROLLERS, load
from conftest import REPO
from quadnmpc.codegen.solution import SOLVED
from quadnmpc.cli.log_report import summary
from quadnmpc.logs.reader import read_run
from quadnmpc.flight.metrics import integral_squared_error

STARTS = [[0.3, 0.0, 1.2], [-0.2, 0.4, 0.8]]


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> tuple[Path, Path]:
    """The paper setting with two near starts and a 4 s limit: a reduced study into a folder."""
    d = tmp_path_factory.mktemp("paper")
    text = (REPO / "configs" / "paper.toml").read_text().replace("tmax = 30.0", "tmax = 4.0")
    text = re.sub(r"starts = \[.*?\n\]", f"starts = {STARTS}", text, flags=re.S)
    (d / "small.toml").write_text(text)
    out = d / "out"
    assert main(["paper", "--backend", "casadi", "--config", str(d / "small.toml"), "--out", str(out),
                 "--study", "table1", "--study", "growth"]) == 0
    return d / "small.toml", out


def read_csv(path: Path) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        return list(csv.DictReader(f))


def alpha_from_log(cfg, path: Path) -> float:
    """min_k (V_k - V_{k+1}) / l(x_k, u_k), with l recomputed from the logged x, u and x_ref."""
    data = read_run(path)
    l = stage_cost(cfg, data.run["controller"])
    steps = data.steps
    ratios = [(a["value_function"] - b["value_function"]) / c
              for a, b in zip(steps, steps[1:]) if (c := l(a["x"], a["u"], a["x_ref"])) > 0]
    return float(min(ratios)) if ratios else float("nan")


def same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def test_table1_is_recomputed_from_the_logs(small):
    config, out = small
    cfg = load(config)
    rows = read_csv(out / "table1.csv")
    assert [(r["run"], r["controller"]) for r in rows] == [(f"S{i}", c) for i in (1, 2) for c in CONTROLLERS]
    for r in rows:
        log = out / r["log"]
        assert log.name == f"{r['controller']}-{r['run']}.mcap"
        s = summary(log)
        assert s["status"] == "finished" and s["controller"] == r["controller"] and s["backend"] == "casadi"
        assert int(r["steps"]) == s["steps"]
        for key in ("rms_mm", "ta_ms", "tma_ms"):
            assert float(r[key]) == s[key], key
        assert float(r["ise_m2s"]) == integral_squared_error(s["rms_mm"], s["steps"], cfg.delta)
        data = read_run(log)
        err = data.array("x")[:, :3] - data.array("x_ref")[:, :3]
        assert math.isclose(float(r["ise_m2s"]), float(np.sum(err**2)) * cfg.delta, rel_tol=1e-9)
        norms = np.linalg.norm(err, axis=1)
        window = round(cfg.scenario.tmax / cfg.delta)
        held = np.concatenate([norms, np.full(window - len(norms), norms[-1])])
        assert math.isclose(float(r["rms_window_mm"]), 1e3 * math.sqrt(np.mean(held**2)), rel_tol=1e-12)
        x = np.vstack([data.array("x"), json.loads(data.result["x_final"])])
        near = np.linalg.norm(x - data.array("x_ref")[0], axis=1) <= 0.1
        assert int(r["steps_10cm"]) == int(np.argmax(near)) and near.any()
        for key in ("converged", "value_monotone", "lyapunov_ok"):
            assert r[key] == str(s[key]), key
        assert same(float(r["alpha_achieved"]), alpha_from_log(cfg, log))
        assert int(r["fallbacks"]) == sum(st["status"] not in SOLVED for st in data.steps)
    for name in ("table1.md", "fig3a.png", "fig3b.png", "growth.md", "growth_horizon.md", "machine.md"):
        assert (out / name).stat().st_size > 0, name
    assert not list(out.glob(".*.tmp")) and not list(out.glob("*.part"))


def test_table1_markdown_states_both_verdicts(small):
    """The (9) verdict names the alpha the flights checked (decrease_alpha), and agrees with the rows."""
    md = (small[1] / "table1.md").read_text()
    assert "V_N decreased monotonically in every run:" in md
    held = all(r["lyapunov_ok"] == "True" for r in read_csv(small[1] / "table1.csv"))
    assert f"(9) held at every step with decrease_alpha = {decrease_alpha(load(small[0])):.3f}: " \
           f"{'yes' if held else 'no'}" in md


def test_growth_ratio_is_the_value_over_the_weighted_distance(small):
    for r in read_csv(small[1] / "growth.csv"):
        assert math.isclose(float(r["ratio"]), float(r["V_N"]) / float(r["Q_norm"]))
        assert r["A1.1 holds"] == str(float(r["ratio"]) <= float(r["gamma_N"]))
    over_horizon = read_csv(small[1] / "growth_horizon.csv")
    assert [int(r["i"]) for r in over_horizon] == list(range(1, 21))
    assert [float(r["gamma_i (25)"]) for r in over_horizon] == certify(load()).gamma
    assert (small[1] / "growth.png").stat().st_size > 0


def floor_two_digits(v: float) -> float:
    e = math.floor(math.log10(v)) - 1
    return math.floor(round(v / 10**e, 9)) * 10**e


@pytest.mark.parametrize("delta,file", paper.DELTA_CONFIGS)
def test_delta_configs_rescale_only_R_and_sigma(delta, file):
    """90 % of each limit of (16) with sigma = delta^2, rounded down to two digits; all else as paper.toml."""
    cfg, base = load(REPO / "configs" / file), load()
    assert cfg.delta == delta and cfg.certificate.sigma == pytest.approx(delta**2, rel=1e-12)
    limits = weight_limits(cfg, cfg.certificate.sigma)
    np.testing.assert_allclose(cfg.R, [floor_two_digits(0.9 * limits[k]) for k in ("r1", "r2", "r3")], rtol=1e-12)
    assert certify(cfg).stable and cfg.horizon == cfg.certificate.lambda_ == 20
    same_rest = cfg.replace(name=base.name, source=base.source, path=base.path, delta=base.delta, R=base.R,
                            certificate=base.certificate)
    assert same_rest == base


def test_out_that_is_a_file_is_one_line_exit_2(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("")
    with pytest.raises(SystemExit) as e:
        main(["paper", "--backend", "casadi", "--only-table", "--out", str(f)])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--out" in err


def test_c_backend_without_the_config_is_one_line_exit_2(small, capsys):
    pytest.importorskip("quadnmpc.pybind.controller")
    with pytest.raises(SystemExit) as e:
        main(["paper", "--backend", "c", "--only-table", "--config", str(small[0]), "--out", str(small[1])])
    assert e.value.code == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "small" in err


def test_publish_replaces_marked_blocks_and_copies_figures(tmp_path):
    out, docs = tmp_path / "out", tmp_path / "docs"
    out.mkdir()
    docs.mkdir()
    (out / "table1.md").write_text("| new |\n")
    (out / "fig3a.png").write_bytes(b"png")
    doc = docs / "results.md"
    doc.write_text("intro\n<!-- BEGIN table1 -->\n| old |\n<!-- END table1 -->\nafter\n")
    assert paper.publish(out, doc) == ["table1"]
    assert doc.read_text() == "intro\n<!-- BEGIN table1 -->\n| new |\n<!-- END table1 -->\nafter\n"
    assert (docs / "figures" / "fig3a.png").read_bytes() == b"png"


def test_planned_runs_counts_every_run_of_the_full_study():
    cfg = load()
    six = 2 * len(cfg.scenario.starts)
    assert paper.planned_runs(["table1"], cfg) == six
    assert paper.planned_runs(paper.STUDIES, cfg) == six * (1 + len(paper.DELTA_CONFIGS) + len(paper.MISMATCH)) \
        + len(paper.CURVES) * len(CONTROLLERS) + lookahead.planned()
