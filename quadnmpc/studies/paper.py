"""Section IV of Gomaa et al. (2022) as one study: Table I and Fig. 3, the growth bound measured,
both certificates (issue 10), the delta study, the look-ahead study, trajectory tracking and
robustness to model mismatch.

Every closed-loop run is flown by flight.fly and logged to MCAP under the output folder; every
table is written as CSV (full precision, one row per run) and Markdown (rounded, for reading) by
paper_tables.py; the figures are paper_figures.py's.
"""
from __future__ import annotations

import os
import platform
import shutil
import subprocess
import time
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable, Iterable

import numpy as np

from . import certificate_study
from . import lookahead
from ..flight.backends import ipopt_version, make_controller
from ..flight.closed_loop import RunResult, hover_reference
from ..codegen import riccati
from ..codegen.certificate import certify, decrease_alpha, performance_index
from ..codegen.config import CONTROLLERS, NX, Config, load
from ..flight.fly import Reference, fly
from .paper_figures import delta_figure, fig3a, fig3b, growth_figure, save_figure
from .paper_tables import Flown, RunRow, row_of, summarise, without_log, write_atomic, write_table
from ..flight.plants import PlantOptions
from ..flight.track import Curve, Tracking, fly_curve, plot_tracking

STUDIES = ("table1", "growth", "certificate", "delta", "lookahead", "tracking", "robustness")
# The delta study: delta -> the config that holds it (R rescaled so that (16) holds with sigma = delta^2).
DELTA_CONFIGS: tuple[tuple[float, str], ...] = (
    (0.01, "delta_0_01.toml"), (0.02, "delta_0_02.toml"), (0.05, "paper.toml"), (0.1, "delta_0_1.toml"))
# Robustness: (tau_scale, gain_scale) of the RK4 plant, true/model; (1, 1) is the RK4 plant without mismatch.
MISMATCH: tuple[tuple[float, float], ...] = ((1.0, 1.0), (0.8, 0.8), (0.8, 1.2), (1.2, 0.8), (1.2, 1.2))
CURVES = (Curve("circle", 1.0, 10.0), Curve("eight", 1.0, 10.0))
TRACK_LAPS = 3
# Assumption A1.1 is checked at rest at these offsets from x_r, m.
GROWTH_OFFSETS: tuple[tuple[str, tuple[float, float, float]], ...] = (
    ("x +1 cm", (0.01, 0.0, 0.0)), ("x +10 cm", (0.1, 0.0, 0.0)), ("x +1 m", (1.0, 0.0, 0.0)),
    ("z +1 cm", (0.0, 0.0, 0.01)), ("z +10 cm", (0.0, 0.0, 0.1)), ("z -50 cm", (0.0, 0.0, -0.5)))

Advance = Callable[[str], None]

# ---- rows -------------------------------------------------------------------------------------

# ---- the runs ---------------------------------------------------------------------------------

class Study:
    """Where runs are logged (`out`), which backend flies them, and the progress callback. Runs of
    the same config on the same plant are flown once and shared between tables."""

    def __init__(self, out: Path, backend: str, configs: Path, advance: Advance = lambda label: None):
        self.out, self.backend, self.configs, self.advance = out, backend, configs, advance
        self._six: dict[tuple[Config, PlantOptions], list[Flown]] = {}

    def fly(self, cfg: Config, controller: str, x0: np.ndarray, x_ref: Reference, options: PlantOptions,
            log: str) -> RunResult:
        result, _ = fly(cfg, controller, self.backend, x0, x_ref, cfg.scenario.tmax, cfg.scenario.tolerance,
                        options, self.out / log, progress=False)
        self.advance(log)
        return result

    def six_runs(self, cfg: Config, options: PlantOptions, folder: str,
                 context: tuple[tuple[str, Any], ...]) -> list[Flown]:
        """Point stabilisation from every [scenario] start S1..S6 to the hover target, both controllers,
        logged as <folder>/<controller>-S<i>.mcap."""
        key = (cfg.replace(source=""), options)  # the same setting, however its file was named
        if key in self._six:
            for f in self._six[key]:
                self.advance(f.row.log)
            return [Flown(replace(f.row, context=context), f.result) for f in self._six[key]]
        x_ref, flown = hover_reference(cfg.scenario.target), []
        for i, start in enumerate(cfg.scenario.starts, 1):
            x0 = np.zeros(NX)
            x0[:3] = start
            for controller in CONTROLLERS:
                log = str(Path(folder) / f"{controller}-S{i}.mcap")
                result = self.fly(cfg, controller, x0, x_ref, options, log)
                flown.append(Flown(row_of(result, cfg, context, f"S{i}", log), result))
        self._six[key] = flown
        return flown


def planned_runs(studies: Iterable[str], cfg: Config) -> int:
    """How many runs the progress bar counts: a run shared between tables ticks in each."""
    six = 2 * len(cfg.scenario.starts)
    studies = list(studies)
    delta = 0 if "delta" not in studies else \
        2 * sum(len(delta_config(Path(cfg.source).parent, f).scenario.starts) for _, f in DELTA_CONFIGS)
    per = {"table1": six, "growth": 0, "certificate": 0, "delta": delta, "lookahead": lookahead.planned(),
           "tracking": len(CURVES) * len(CONTROLLERS),
           "robustness": len(MISMATCH) * six}
    return sum(per[s] for s in studies)


def delta_config(configs: Path, file: str) -> Config:
    """One setting of the delta study, from the folder of configs the study was given."""
    return load(configs / file)


# ---- writing ----------------------------------------------------------------------------------

# ---- Table I and Fig. 3 -----------------------------------------------------------------------

def verdicts(rows: list[RunRow], alpha: float) -> str:
    """Whether V_N decreased monotonically in every run, and whether (9) held at every step with the
    alpha the flights checked it with (their decrease_alpha)."""
    def count(pred: Callable[[RunRow], bool], c: str) -> str:
        sub = [r for r in rows if r.controller == c]
        return f"{c} {sum(map(pred, sub))}/{len(sub)}"
    mono = all(r.value_monotone for r in rows)
    lyap = all(r.lyapunov_ok for r in rows)
    alphas = ", ".join(f"{c} {np.nanmin([r.alpha_achieved for r in rows if r.controller == c]):.3f}"
                       for c in CONTROLLERS)
    return (f"V_N decreased monotonically in every run: {'yes' if mono else 'no'} "
            f"({', '.join(count(lambda r: r.value_monotone, c) for c in CONTROLLERS)} runs)\n"
            f"(9) held at every step with decrease_alpha = {alpha:.3f}: {'yes' if lyap else 'no'} "
            f"({', '.join(count(lambda r: r.lyapunov_ok, c) for c in CONTROLLERS)} runs); "
            f"smallest achieved alpha: {alphas}. The certificate is the proposed controller's; (9) is "
            "shown for the baseline for comparison only. alpha_achieved is n/a when a fallback left V_N undefined.\n")


def table1(study: Study, cfg: Config) -> str:
    """Table I and Fig. 3: six starts, both controllers, the Euler plant (11)."""
    flown = study.six_runs(cfg, PlantOptions(), ".", ())
    rows = [f.row for f in flown]
    md = write_table(study.out, "table1", [r.as_dict() for r in rows], [without_log(r.as_dict()) for r in rows],
                     verdicts(rows, decrease_alpha(cfg)))
    save_figure(fig3a(flown, cfg), study.out / "fig3a.png")
    save_figure(fig3b(flown), study.out / "fig3b.png")
    return md


# ---- Assumption A1.1 measured -----------------------------------------------------------------

def growth_cases(cfg: Config) -> list[tuple[str, np.ndarray]]:
    """Initial states at rest: small and large offsets from x_r, and the starts S1..S6."""
    x_ref = hover_reference(cfg.scenario.target)
    positions = [(name, x_ref[:3] + np.array(d)) for name, d in GROWTH_OFFSETS]
    positions += [(f"S{i}", np.array(s)) for i, s in enumerate(cfg.scenario.starts, 1)]
    cases = []
    for name, p in positions:
        x0 = x_ref.copy()
        x0[:3] = p
        cases.append((name, x0))
    return cases


def growth_ratio(ctl: Any, cfg: Config, x0: np.ndarray) -> tuple[float, float, str]:
    """V_i(x0), ||x0 - x_r||^2_Q (= min_u l(x0, u): u = u~(x0) zeroes the input term) and the status."""
    x_ref = hover_reference(cfg.scenario.target)
    ctl.reset()
    sol = ctl.solve(x0, x_ref)
    dx = x0 - x_ref
    return sol.value_function, float(dx @ (np.array(cfg.Q) * dx)), sol.status


def growth(study: Study, cfg: Config) -> str:
    """Assumption A1.1 measured: V_N(x0) / ||x0 - x_r||^2_Q of the proposed OCP against gamma_N (growth.*),
    and the growth over the horizon, V_i / l* for i = 2..N (growth_horizon.*, growth.png)."""
    gamma = certify(cfg).gamma
    ctl = make_controller(cfg, "proposed", study.backend)
    rows = []
    for name, x0 in growth_cases(cfg):
        V, q, status = growth_ratio(ctl, cfg, x0)
        rows.append({"case": name, "distance_m": float(np.linalg.norm(x0[:3] - cfg.scenario.target)),
                     "status": status, "V_N": V, "Q_norm": q, "ratio": V / q, "gamma_N": gamma[-1],
                     "A1.1 holds": bool(V <= gamma[-1] * q)})
    note = ("ratio = V_N(x0) / ||x0 - x_r||^2_Q for x0 at rest; Assumption A1.1 with the paper's growth bound "
            f"(25) needs ratio <= gamma_N = {gamma[-1]:.3f} (N = {cfg.horizon}, lambda = {cfg.certificate.lambda_}).")
    md = write_table(study.out, "growth", rows, note=note)
    return md + "\n" + growth_over_horizon(study, cfg, gamma)


def growth_over_horizon(study: Study, cfg: Config, gamma: list[float]) -> str:
    """gamma_i measured as max over the cases of V_i(x0) / l*(x0), i = 2..N, with the casadi backend
    (the C library holds the configured N only); gamma_1 = 1 since u~(x0) is admissible at rest."""
    cases, measured, worst = growth_cases(cfg), [1.0], ["-"]
    for i in range(2, cfg.horizon + 1):
        ctl = make_controller(cfg.replace(horizon=i), "proposed", "casadi")
        ratios = []
        for name, x0 in cases:
            V, q, _ = growth_ratio(ctl, cfg, x0)
            ratios.append((V / q, name))
        best = max(ratios)
        measured.append(best[0])
        worst.append(best[1])
    numeric = riccati.growth(cfg, cfg.horizon)
    rows = [{"i": i, "gamma_i (25)": g, "gamma_i measured": m, "attained at": w, "gamma_i numeric": n}
            for i, (g, m, w, n) in enumerate(zip(gamma, measured, worst, numeric), 1)]
    note = (f"alpha_N of (8) from the measured growth: {performance_index(measured):.3f}, from the numeric growth: "
            f"{performance_index(numeric):.3f} (from (25): {performance_index(gamma):.3f}). The measured gamma_i is "
            "a lower bound on the growth A1.1 needs (a max over a few states at rest only); the numeric gamma_i is "
            "the max over every direction near hover (Riccati recursion of the linearised OCP).")
    save_figure(growth_figure(gamma, measured, numeric), study.out / "growth.png")
    return write_table(study.out, "growth_horizon", rows, note=note)


# ---- both certificates -------------------------------------------------------------------------

def certificate_part(study: Study, cfg: Config) -> str:
    """The paper's and the numeric certificate for Kamel's and unit Q (certificates.*), and the
    Riccati growth against Ipopt at sampled states (growth_numeric.*)."""
    rows, note = certificate_study.certificates(cfg)
    md = write_table(study.out, "certificates", rows, note=note)
    rows, note = certificate_study.growth_checks(cfg, make_controller(cfg, "proposed", study.backend),
                                                 growth_cases(cfg))
    return md + "\n" + write_table(study.out, "growth_numeric", rows, note=note)


# ---- the look-ahead study ---------------------------------------------------------------------

def lookahead_part(study: Study) -> str:
    """N x delta for both controllers (lookahead.*, lookahead.png); always the casadi backend."""
    runs = lookahead.fly_all(study.out, study.configs, study.advance)
    rows = lookahead.summary(runs, study.configs)
    note = lookahead.NOTE.format(starts=", ".join(f"S{i}" for i in lookahead.STARTS))
    md = write_table(study.out, "lookahead", lookahead.per_run(runs), rows, note)
    save_figure(lookahead.figure(rows), study.out / "lookahead.png")
    return md


# ---- the delta study --------------------------------------------------------------------------

def delta_study(study: Study) -> str:
    """The six runs for delta in {0.01, 0.02, 0.05, 0.1} s, each from its config in configs/."""
    flown_all, summary = [], []
    for delta, file in DELTA_CONFIGS:
        cfg = delta_config(study.configs, file)
        context = (("delta_s", cfg.delta), ("config", cfg.name))
        # paper.toml's runs are Table I's when both are run (shared, logged once); flown alone they go
        # to delta/paper/, so that they never overwrite the logs of an earlier table1.csv.
        flown = study.six_runs(cfg, PlantOptions(), f"delta/{cfg.name}", context)
        flown_all += flown
        summary += summarise(flown, context, cfg.delta)
    note = ("Means over the six runs S1..S6; mean_time_s = mean_steps x delta; min_alpha_achieved over the runs "
            "where it is defined (no fallback). R is rescaled per delta so that "
            "(16) holds with sigma = delta^2 (configs/delta_*.toml), so alpha_N = "
            f"{certify(delta_config(study.configs, 'paper.toml')).alpha_N:.3f} at every delta.")
    md = write_table(study.out, "delta_study", [f.row.as_dict() for f in flown_all], summary, note)
    save_figure(delta_figure(summary), study.out / "delta_study.png")
    return md


# ---- tracking ---------------------------------------------------------------------------------

def tracking(study: Study, cfg: Config) -> str:
    """A circle and a figure-eight, both controllers, Euler plant; tracking_<shape>.png per curve."""
    rows = []
    for curve in CURVES:
        runs: list[Tracking] = []
        for controller in CONTROLLERS:
            log = f"tracking/{curve.shape}-{controller}.mcap"
            runs.append(fly_curve(cfg, controller, study.backend, curve, TRACK_LAPS, PlantOptions(),
                                  study.out / log, progress=False))
            study.advance(log)
            rows.append({**runs[-1].as_json(), "log": log})
        save_figure(plot_tracking(runs), study.out / f"tracking_{curve.shape}.png")
    md_rows = [without_log(r) for r in rows]
    note = (f"{TRACK_LAPS} laps from the curve's start at its velocity; rms_mm over the whole run, rms_settled_mm "
            "and max_settled_mm after the first (settling) lap; errors at the sampling instants.")
    return write_table(study.out, "tracking", rows, md_rows, note)


# ---- robustness -------------------------------------------------------------------------------

def robustness(study: Study, cfg: Config) -> str:
    """The six runs on the RK4 plant (10) with the attitude loop's tau and K off by +-20 %."""
    flown_all, summary = [], []
    for tau_scale, gain_scale in MISMATCH:
        options = PlantOptions(kind="rk4", tau_scale=tau_scale, gain_scale=gain_scale)
        context = (("tau_scale", tau_scale), ("gain_scale", gain_scale))
        flown = study.six_runs(cfg, options, f"robustness/tau{tau_scale:g}-gain{gain_scale:g}", context)
        flown_all += flown
        summary += summarise(flown, context, cfg.delta)
    note = ("RK4 plant, dt = 1 ms; true tau = tau_scale x model's, true K = gain_scale x model's (both axes). "
            "Means over S1..S6 (min_alpha_achieved over the runs without a fallback); (9) is checked with the "
            f"flights' decrease_alpha = {decrease_alpha(cfg):.3f} although no certificate covers a mismatch.")
    return write_table(study.out, "robustness", [f.row.as_dict() for f in flown_all], summary, note)


# ---- the machine and the docs -----------------------------------------------------------------

def machine(study: Study, cfg: Config) -> str:
    """What the solve times were measured on."""
    try:
        lscpu = subprocess.run(["lscpu"], capture_output=True, text=True, timeout=10).stdout
    except (OSError, subprocess.SubprocessError):
        lscpu = ""
    fields = dict(line.split(":", 1) for line in lscpu.splitlines() if ":" in line)
    cpu = fields.get("Model name", platform.processor() or "unknown").strip()
    cores = fields.get("CPU(s)", str(os.cpu_count())).strip()
    import casadi
    ctl = make_controller(cfg, cfg.controller, study.backend)
    md = (f"- CPU: {cpu}, {cores} CPU(s) (`lscpu`); {platform.system()} {platform.release()}\n"
          f"- Python {platform.python_version()}, CasADi {casadi.__version__}, Ipopt: {ipopt_version(ctl)}\n"
          f"- backend: {study.backend}; generated {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}\n")
    write_atomic(study.out / "machine.md", md)
    return md


BEGIN, END = "<!-- BEGIN {} -->", "<!-- END {} -->"


def publish(out: Path, doc: Path) -> list[str]:
    """Copy the figures to <doc's folder>/figures/ and replace each block between
    `<!-- BEGIN name -->` and `<!-- END name -->` in `doc` by out/<name>.md. Returns the blocks replaced."""
    figures = doc.parent / "figures"
    figures.mkdir(parents=True, exist_ok=True)
    for png in sorted(out.glob("*.png")):
        shutil.copyfile(png, figures / png.name)
    text, done = doc.read_text(), []
    for md in sorted(out.glob("*.md")):
        begin, end = BEGIN.format(md.stem), END.format(md.stem)
        if begin in text and end in text:
            head, rest = text.split(begin, 1)
            text = f"{head}{begin}\n{md.read_text()}{end}{rest.split(end, 1)[1]}"
            done.append(md.stem)
    write_atomic(doc, text)
    return done


# ---- the whole study --------------------------------------------------------------------------

def run_studies(studies: Iterable[str], cfg: Config, study: Study) -> dict[str, str]:
    """The chosen parts in a fixed order (Table I first, so the delta study reuses its runs);
    returns the Markdown of each part, and the machine's."""
    parts: dict[str, Callable[[], str]] = {
        "table1": lambda: table1(study, cfg), "growth": lambda: growth(study, cfg),
        "certificate": lambda: certificate_part(study, cfg), "lookahead": lambda: lookahead_part(study),
        "delta": lambda: delta_study(study), "tracking": lambda: tracking(study, cfg),
        "robustness": lambda: robustness(study, cfg)}
    chosen = set(studies)
    out = {"machine": machine(study, cfg)}
    out.update({name: parts[name]() for name in STUDIES if name in chosen})
    return out
