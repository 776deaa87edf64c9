"""codegen/emit.py and `quadnmpc codegen`: deterministic output, generated/ up to date, refusal of
horizons the certificate does not cover, atomic writes, prefixed symbols."""
from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from quadnmpc.cli import main as cli_main
from quadnmpc.codegen import descriptor, emit
from quadnmpc.codegen.certificate import certified_stable, certify, decrease_alpha, verdicts
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from conftest import REPO
from quadnmpc.codegen.ocp import IPOPT_OPTIONS

GENERATED = REPO / "generated"


def tree(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir())}


def config_with(tmp_path: Path, name: str, **replace: str) -> Path:
    """A copy of paper.toml with some `key = value` lines replaced."""
    text = DEFAULT_CONFIG.read_text()
    for key, value in replace.items():
        text, n = re.subn(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
        assert n == 1, key
    p = tmp_path / f"{name}.toml"
    p.write_text(text)
    return p


@pytest.fixture(scope="module")
def paper_once(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("gen") / "generated"
    emit.generate([DEFAULT_CONFIG], out)
    return out


def test_generation_is_deterministic(paper_once: Path, tmp_path: Path) -> None:
    again = tmp_path / "generated"
    emit.generate([DEFAULT_CONFIG], again)
    assert tree(again) == tree(paper_once)


def test_generated_in_git_is_fresh(tmp_path: Path) -> None:
    """generated/ equals what `make codegen` writes now (run it when this fails)."""
    fresh = tmp_path / "generated"
    emit.generate(sorted((REPO / "configs").glob("*.toml")), fresh)
    committed, new = tree(GENERATED), tree(fresh)
    for t, out in ((committed, GENERATED), (new, fresh)):  # config_path is relative to the folder
        man = json.loads(t["manifest.json"])
        assert all(Path(out / v["config_path"]).resolve() == REPO / "configs" / v["config"] for v in man["variants"])
        t["manifest.json"] = json.dumps({**man, "variants": [{**v, "config_path": ""} for v in man["variants"]]})
    assert sorted(committed) == sorted(new), "generated/ is stale: run `make codegen`"
    stale = [name for name in new if committed[name] != new[name]]
    assert not stale, f"generated/ is stale ({', '.join(stale)}): run `make codegen`"


def test_outputs_and_manifest(paper_once: Path) -> None:
    cfg = load(DEFAULT_CONFIG)
    names = sorted(p.name for p in paper_once.iterdir())
    assert names == sorted([
        "manifest.json",
        "qn_gen_proposed_n20.c", "qn_gen_proposed_n20.h",
        "qn_gen_terminal_n20.c", "qn_gen_terminal_n20.h",
        "qn_problem_paper_proposed.c", "qn_problem_paper_proposed.h",
        "qn_problem_paper_terminal.c", "qn_problem_paper_terminal.h",
    ])
    man = json.loads((paper_once / "manifest.json").read_text())
    import casadi
    assert man["casadi_version"] == casadi.__version__ and man["abi_version"] == emit.ABI_VERSION
    by_name = {v["name"]: v for v in man["variants"]}
    assert set(by_name) == {"paper_proposed", "paper_terminal"}
    for v in by_name.values():
        assert v["digest"] == cfg.digest and v["horizon"] == cfg.horizon
        assert (v["n_w"], v["n_g"], v["n_p"]) == (20 * 11 + 8, 21 * 8, 22 * 8 + 8 + 3 + 64 + 7 + 3 + 2)
        assert v["functions"] == f"qn_gen_{v['controller']}_n20"
        assert v["stabilizing_horizon"] == certify(cfg).stabilizing_horizon
    for name, digest in man["files"].items():
        assert emit.sha256(paper_once / name) == digest


def test_descriptor_carries_config(paper_once: Path) -> None:
    cfg = load(DEFAULT_CONFIG)
    src = (paper_once / "qn_problem_paper_terminal.c").read_text()
    assert "const qn_problem qn_problem_paper_terminal = {" in src
    assert f'.config_digest = "{cfg.digest}"' in src
    assert ".controller = QN_CONTROLLER_TERMINAL" in src
    assert f".default_options = {{.tol = 1e-08, .max_iter = {cfg.solver.max_iter}," in src
    assert f'{{"mu_strategy", QN_IPOPT_STR, "{IPOPT_OPTIONS["mu_strategy"]}", 0, 0.0}}' in src
    assert re.search(r"\.alpha_N = [0-9.e-]+,", src)
    assert "time" not in src.lower().replace("max_cpu_time", "")  # no timestamps


def test_every_generated_symbol_has_the_function_set_prefix(paper_once: Path) -> None:
    for fs in ("qn_gen_proposed_n20", "qn_gen_terminal_n20"):
        src = (paper_once / f"{fs}.c").read_text()
        exported = re.findall(r"^CASADI_SYMBOL_EXPORT [\w* ]+?\b(\w+)\(", src, flags=re.M)
        assert exported and all(name.startswith(f"{fs}_") for name in exported)
        for f in emit.FUNCTIONS:
            assert f"{fs}_{f}" in exported
        # non-static file-scope definitions other than the exported ones
        others = re.findall(r"^(?!static|CASADI_SYMBOL_EXPORT|#|\s|/|}|$)[\w ]+\b(\w+)\(", src, flags=re.M)
        # CasADi's helpers (casadi_sq, casadi_fmax, ...) are renamed by its CASADI_PREFIX macro
        prefixed = dict(re.findall(r"^#define (casadi_\w+) CASADI_PREFIX\((\w+)\)", src, flags=re.M))
        assert re.search(rf"#define CASADI_PREFIX\(ID\) {fs}__ ## ID", src, flags=re.M)
        assert all(name.startswith(f"{fs}_") or name in prefixed for name in others), others


def test_one_function_set_serves_every_setting_of_a_horizon(tmp_path: Path) -> None:
    """Weights, airframe and delta are numbers in the descriptor, not in the functions: two
    settings that differ in all of them share byte-identical function sets."""
    other = config_with(tmp_path, "other", delta="0.04", tau_phi="0.1", g="9.80665",
                        Q="[40.0, 40.0, 60.0, 40.0, 40.0, 50.0, 20.0, 20.0]")
    out = tmp_path / "out"
    emit.generate([DEFAULT_CONFIG, other], out, allow_unstable=True)
    man = json.loads((out / "manifest.json").read_text())
    assert sorted(n for n in man["files"] if n.startswith("qn_gen_")) == [
        "qn_gen_proposed_n20.c", "qn_gen_proposed_n20.h", "qn_gen_terminal_n20.c", "qn_gen_terminal_n20.h"]
    assert {v["functions"] for v in man["variants"]} == {"qn_gen_proposed_n20", "qn_gen_terminal_n20"}
    a = (out / "qn_problem_paper_proposed.c").read_text()
    b = (out / "qn_problem_other_proposed.c").read_text()
    assert "qn_gen_proposed_n20_nlp_hess_l" in a and "qn_gen_proposed_n20_nlp_hess_l" in b
    assert ".delta = 0.04," in b and ".delta = 0.05," in a


def test_refuses_horizon_below_stabilizing_horizon(tmp_path: Path) -> None:
    short = config_with(tmp_path, "short", horizon="3")
    cfg = load(short)
    assert cfg.horizon < certify(cfg).stabilizing_horizon
    out = tmp_path / "out"
    with pytest.raises(emit.UnstableHorizonError, match="below the stabilizing horizon") as e:
        emit.generate([short], out)
    assert isinstance(e.value, ValueError) and "\n" not in str(e.value)
    assert not out.exists()
    files = emit.generate([short], out, allow_unstable=True)
    assert (out / "qn_problem_short_proposed.c") in files


def test_cli_refusal_is_one_line_and_exit_2(tmp_path: Path, capsys) -> None:
    short = config_with(tmp_path, "short", horizon="3")
    with pytest.raises(SystemExit) as e:
        cli_main(["codegen", "--config", str(short), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("quadnmpc: error: ") and err.count("\n") == 1 and "--allow-unstable" in err
    with pytest.raises(SystemExit) as e:
        cli_main(["codegen", "--config", str(tmp_path / "missing.toml"), "--out", str(tmp_path / "out")])
    assert e.value.code == 2
    assert not (tmp_path / "out").exists()


def test_cli_writes(tmp_path: Path, capsys) -> None:
    out = tmp_path / "out"
    assert cli_main(["codegen", "--config", str(DEFAULT_CONFIG), "--out", str(out)]) == 0
    assert (out / "qn_problem_paper_proposed.c").is_file()
    assert str(out / "manifest.json") in capsys.readouterr().out


def test_failure_leaves_previous_output(tmp_path: Path, monkeypatch, paper_once: Path) -> None:
    out = tmp_path / "generated"
    emit.generate([DEFAULT_CONFIG], out)
    before = tree(out)
    calls = []

    def failing(v, o, d):
        calls.append(v.name)
        if len(calls) == 2:
            raise OSError("disk full")
        return real(v, o, d)

    real = emit.write_descriptor
    monkeypatch.setattr(emit, "write_descriptor", failing)
    with pytest.raises(OSError):
        emit.generate([DEFAULT_CONFIG], out)
    assert tree(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["generated"]  # no temp dirs left


def test_refuses_to_replace_foreign_directory(tmp_path: Path) -> None:
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(emit.CodegenError, match="not written by codegen"):
        emit.generate([DEFAULT_CONFIG], tmp_path)
    assert (tmp_path / "notes.txt").read_text() == "mine"


def test_duplicate_config_names_refused(tmp_path: Path) -> None:
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    pa, pb = config_with(a, "same"), config_with(b, "same")
    with pytest.raises(emit.CodegenError, match="same variant names"):
        emit.generate([pa, pb], tmp_path / "out")


def test_casadi_is_pinned_to_the_version_that_wrote_generated() -> None:
    """Another CasADi writes other C: the committed generated/ is only reproducible with its own."""
    import tomllib
    deps = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    written_with = json.loads((REPO / "generated" / "manifest.json").read_text())["casadi_version"]
    assert f"casadi=={written_with}" in deps


def test_descriptor_records_both_verdicts(paper_once: Path) -> None:
    """The config's method is the descriptor's alpha_N; both methods' verdicts are recorded next to
    it, and only a certificate that holds makes a variant certified: the paper's alpha_N 0.92 says
    stable but is refuted, the numeric one is negative at N = 20, so certified_stable is 0; the
    monitor's bar decrease_alpha is then 0 ("V_N decreases")."""
    cfg = load(DEFAULT_CONFIG)
    src = (paper_once / "qn_problem_paper_proposed.c").read_text()
    v = verdicts(cfg)
    assert f'.certificate_method = "{cfg.certificate.method}",' in src
    assert f".alpha_N = {descriptor.c_double(v[cfg.certificate.method]['alpha_N'])}," in src
    assert v["paper"]["stable"] and v["paper"]["refuted"] and v["numeric"]["alpha_N"] < 0
    for m in ("paper", "numeric"):
        sh = v[m]["stabilizing_horizon"]
        assert f'{{"{m}", 1, {descriptor.c_double(v[m]["alpha_N"])}, {sh}, 0}}' in src
    assert ".certified_stable = 0," in src and ".decrease_alpha = 0.0, .disturbance_observer = 0}," in src


def test_a_holding_certificate_certifies_and_sets_the_monitors_bar(tmp_path: Path) -> None:
    """At N = 45 the numeric alpha_N of the paper setting is > 0: certified_stable = 1 and
    decrease_alpha is that alpha_N, unless [solver] decrease_alpha says otherwise."""
    cfg = load(DEFAULT_CONFIG, {"mpc.horizon": 45})
    alpha = certify(cfg, "numeric").alpha_N
    assert alpha > 0 and certified_stable(cfg) and decrease_alpha(cfg) == alpha
    assert decrease_alpha(load(DEFAULT_CONFIG, {"mpc.horizon": 45, "solver.decrease_alpha": -0.5})) == -0.5
    assert not certified_stable(load(DEFAULT_CONFIG))


def _codegen_imports(module: str, seen: set[str]) -> set[str]:
    """The codegen/ modules `module` imports, transitively (from the source: `from . import x`,
    `from .x import y`)."""
    import ast
    tree_ = ast.parse((Path(emit.__file__).parent / f"{module}.py").read_text())
    for node in ast.walk(tree_):
        if isinstance(node, ast.ImportFrom) and node.level == 1:
            names = [node.module] if node.module else [a.name for a in node.names]
            for name in names:
                if name not in seen:
                    seen.add(name)
                    _codegen_imports(name, seen)
    return seen


def test_manifest_hashes_every_source_that_reaches_a_descriptor() -> None:
    """emit.py and every codegen module it imports, directly or not (certificate.py's alpha_N and (16)
    gains, riccati.py's T and cold-start gain, config.py's defaults), are hashed in the manifest."""
    reaching = _codegen_imports("emit", {"emit"})
    assert {"certificate", "riccati", "config", "model", "ocp"} <= reaching
    assert sorted(f"{m}.py" for m in reaching) == sorted(emit.MODEL_SOURCES)
    man = json.loads((GENERATED / "manifest.json").read_text())
    assert sorted(man["model_sources"]) == sorted(emit.MODEL_SOURCES)


def test_stale_when_solver_options_or_a_source_changed(paper_once: Path, tmp_path: Path) -> None:
    """A changed [solver] tol (it is the descriptor's default option) or a changed certificate.py
    (alpha_N) makes a generated directory stale; the committed generated/ is not."""
    assert emit.stale(paper_once, [DEFAULT_CONFIG]) == []
    assert emit.stale(GENERATED, sorted((REPO / "configs").glob("*.toml"))) == []
    tol = config_with(tmp_path, "paper", tol="1e-6")
    assert load(tol).digest == load(DEFAULT_CONFIG).digest  # the OCP is the same ...
    assert emit.stale(paper_once, [tol]) == [            # ... but not the descriptors' default options
        f"paper_proposed: {tol} changed since it was generated", f"paper_terminal: {tol} changed since it was generated"]
    method = tmp_path / "method" / "paper.toml"
    method.parent.mkdir()
    method.write_text(DEFAULT_CONFIG.read_text().replace("rho = 1 ", 'method = "numeric"\nrho = 1 ', 1))
    assert len(emit.stale(paper_once, [method])) == 2  # the enforced certificate's alpha_N
    sources = tmp_path / "codegen"
    sources.mkdir()
    for name in emit.MODEL_SOURCES:
        (sources / name).write_bytes((Path(emit.__file__).parent / name).read_bytes())
    assert emit.stale(paper_once, [DEFAULT_CONFIG], sources) == []
    with (sources / "certificate.py").open("a") as f:
        f.write("# a change\n")
    assert emit.stale(paper_once, [DEFAULT_CONFIG], sources) == ["certificate.py changed"]
    (sources / "certificate.py").unlink()
    assert emit.stale(paper_once, [DEFAULT_CONFIG], sources) == ["certificate.py changed"]
    assert emit.stale(tmp_path / "nowhere", [DEFAULT_CONFIG]) == [f"{tmp_path / 'nowhere'}: no readable manifest.json"]
