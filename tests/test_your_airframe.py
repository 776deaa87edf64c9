"""docs/your_airframe.md end to end, as a user outside the tree: a Crazyflie-class config in a
temporary folder -> codegen -> a library of its own (make build install GENERATED=... QN_BUILD=...)
-> run -> hil -> a 2-flight campaign, and a firmware program linked against the install. Short:
a few simulated seconds."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]

CF = """\
# A Crazyflie-class airframe, identified: attitude loop tau 0.06 s, K 1.0
name = "cf"
controller = "proposed"

[airframe]
tau_phi = 0.06
K_phi = 1.0
tau_theta = 0.06
K_theta = 1.0
g = 9.81

[mpc]
delta = 0.02
horizon = 25

[weights]
Q = [80.0, 80.0, 120.0, 80.0, 80.0, 100.0, 10.0, 10.0]
R = [0.002, 1.0, 1.0]

[bounds]
thrust = [5.0, 15.0]
roll_cmd_deg = [-25.0, 25.0]
pitch_cmd_deg = [-25.0, 25.0]
roll_deg = [-25.0, 25.0]
pitch_deg = [-25.0, 25.0]

[certificate]
sigma = 0.0004
lambda = 25
method = "numeric"

[scenario]
tmax = 2.0
starts = [[0.3, 0.2, 1.2], [-0.2, 0.1, 0.9]]
"""

FIRMWARE = """\
#include <stdio.h>
#include "quadnmpc.h"
#include "qn_problem_cf_proposed.h"
int main(void) {
    double x[QN_NX] = {0.3, 0.2, 1.2, 0, 0, 0, 0, 0}, ref[QN_NX] = {0, 0, 1, 0, 0, 0, 0, 0}, u[QN_NU];
    qn_stats st;
    qn_solver *s = qn_create(&qn_problem_cf_proposed, NULL);
    qn_status rc = s ? qn_solve(s, x, ref, u, &st) : QN_ERR_NULL;
    printf("%s %d %g\\n", qn_status_string(rc), QN_CF_PROPOSED_HORIZON, u[0]);
    qn_free(s);
    return rc == QN_OK ? 0 : 1;
}
"""


def sh(cmd: list[str], env: dict[str, str] | None = None, code: int = 0) -> subprocess.CompletedProcess[str]:
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=env and env.get("PWD"))
    assert out.returncode == code, f"{' '.join(map(str, cmd))}: exit {out.returncode}\n{out.stdout}\n{out.stderr}"
    return out


@pytest.fixture(scope="module")
def airframe(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The user's folder after the page's first two commands."""
    if not (ROOT / "build" / "obj" / "runtime").exists():
        pytest.skip("no build/: run `make build` first (make test does)")
    home = tmp_path_factory.mktemp("cf")
    (home / "cf.toml").write_text(CF)
    quadnmpc = [sys.executable, "-m", "quadnmpc"]
    out = sh(quadnmpc + ["codegen", "--config", str(home / "cf.toml"), "--out", str(home / "generated"),
                         "--allow-unstable"])
    assert "numeric certificate: alpha_N = -0.3833 at N = 25, stabilizing horizon 55: not certified" in out.stderr
    # the runtime's objects as make build left them (mtimes kept: only the generated code compiles)
    shutil.copytree(ROOT / "build" / "obj" / "runtime", home / "build" / "obj" / "runtime")
    sh(["make", "-s", "-C", str(ROOT), "--no-print-directory", "-j2", "build", "install",
        f"GENERATED={home / 'generated'}", f"QN_BUILD={home / 'build'}", f"PREFIX={home / 'prefix'}"])
    return home


def flies(home: Path, *args: str) -> dict:
    env = {**os.environ, "QUADNMPC_BUILD": str(home / "build"), "PWD": str(home)}
    out = sh([sys.executable, "-m", "quadnmpc", *args, "--json"], env=env)
    return json.loads(out.stdout)


def test_the_library_has_only_the_users_variants(airframe: Path) -> None:
    man = json.loads((airframe / "generated" / "manifest.json").read_text())
    assert [v["name"] for v in man["variants"]] == ["cf_proposed", "cf_terminal"]
    assert {v["config_path"] for v in man["variants"]} == {"../cf.toml"}
    assert (airframe / "prefix" / "include" / "qn_problem_cf_proposed.h").exists()
    assert not (airframe / "prefix" / "include" / "qn_problem_paper_proposed.h").exists()


def test_run_hil_and_a_campaign_fly_it(airframe: Path) -> None:
    run = flies(airframe, "run", "--config", "cf.toml", "--log", "run.mcap")
    hil = flies(airframe, "hil", "--config", "cf.toml", "--log", "hil.mcap", "--loss", "0.05")
    assert run["steps"] == hil["steps"] == 100 and run["controller"] == "proposed"
    assert run["rms_mm"] == pytest.approx(hil["rms_mm"], rel=0.05)
    assert run["value_monotone"]
    (airframe / "camp.toml").write_text('[campaign]\nconfigs = ["cf.toml"]\ncontrollers = ["terminal"]\n'
                                        '[starts]\nlist = [[0.3, 0.2, 1.2], [-0.2, 0.1, 0.9]]\n[stop]\ntmax = 1.0\n')
    camp = flies(airframe, "campaign", "camp.toml", "--out", "camp", "--workers", "1")
    assert camp["flown"] == 2 and camp["failed"] == 0


def test_firmware_links_the_install(airframe: Path) -> None:
    (airframe / "fw.c").write_text(FIRMWARE)
    pc = {**os.environ, "PKG_CONFIG_PATH": str(airframe / "prefix" / "lib" / "pkgconfig")}
    flags = sh(["pkg-config", "--cflags", "--libs", "--static", "quadnmpc"], env=pc).stdout.split()
    sh(["cc", "-std=c99", "-o", str(airframe / "fw"), str(airframe / "fw.c"),
        str(airframe / "prefix" / "lib" / "libquadnmpc.a"), *flags])
    assert sh([str(airframe / "fw")]).stdout.split()[:2] == ["ok", "25"]


def test_an_edited_config_is_caught_before_it_flies_and_make_build_regenerates_it(airframe: Path) -> None:
    cfg = airframe / "cf.toml"
    cfg.write_text(CF.replace("K_phi = 1.0", "K_phi = 0.95"))
    env = {**os.environ, "QUADNMPC_BUILD": str(airframe / "build"), "PWD": str(airframe)}
    err = sh([sys.executable, "-m", "quadnmpc", "run", "--config", "cf.toml"], env=env, code=2).stderr
    assert err.count("\n") == 1 and "variant cf_proposed" in err and "cf.toml" in err
    assert (f"--out {airframe / 'generated'} --allow-unstable` and `quadnmpc build --generated {airframe / 'generated'} "
            f"--out {airframe / 'build'}`") in err
    sh(["make", "-s", "-C", str(ROOT), "--no-print-directory", "build", "QN_CODEGEN_FLAGS=--allow-unstable",
        f"GENERATED={airframe / 'generated'}", f"QN_BUILD={airframe / 'build'}"])
    assert flies(airframe, "run", "--config", "cf.toml", "--tmax", "0.1", "--log", "again.mcap")["steps"] == 5


def test_quadnmpc_build_says_why_codegen_refused_an_edited_config(tmp_path: Path) -> None:
    """An edited config below the stabilizing horizon: the build's regeneration is refused, and
    `quadnmpc build` says codegen's own line (not a make line with a package hint)."""
    (tmp_path / "cf.toml").write_text(CF)
    quadnmpc = [sys.executable, "-m", "quadnmpc"]
    sh(quadnmpc + ["codegen", "--config", str(tmp_path / "cf.toml"), "--out", str(tmp_path / "generated"),
                   "--allow-unstable"])
    os.utime(tmp_path / "cf.toml", (2e9, 2e9))  # edited after it was generated
    err = sh(quadnmpc + ["build", "--generated", str(tmp_path / "generated"), "--out", str(tmp_path / "b")],
             code=2).stderr
    assert err.count("\n") == 1 and "below the stabilizing horizon 55" in err and "--allow-unstable" in err
    assert "make" not in err and "Debian" not in err


def test_a_failed_build_names_a_debian_package_only_when_one_is_missing() -> None:
    from quadnmpc.pybind.own_build import failure
    stop = "make: *** [c_runtime/build.mk:97: b/obj/runtime/kkt_ldl.c.o] Error 1"
    assert failure(2, f"c_runtime/src/kkt_ldl.c:9:10: fatal error: amd.h: No such file or directory\n{stop}") == (
        "make failed (exit 2): c_runtime/src/kkt_ldl.c:9:10: fatal error: amd.h: No such file or directory "
        "(install Debian's libsuitesparse-dev)")
    assert failure(2, "/usr/bin/ld: cannot find -lipopt: No such file or directory\n"
                      f"collect2: error: ld returned 1 exit status\n{stop}").endswith("(install Debian's coinor-libipopt-dev)")
    assert failure(2, f"generated/qn_gen.c:3:1: error: expected ';' before '}}' token\n{stop}") == (
        "make failed (exit 2): generated/qn_gen.c:3:1: error: expected ';' before '}' token")


def test_an_edited_config_below_its_horizon_is_told_to_regenerate_with_allow_unstable(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The manifest says cf_* were generated with --allow-unstable: the fix for an edited cf.toml
    carries the flag (codegen without it is refused)."""
    from quadnmpc.codegen.config import load
    from quadnmpc.pybind.controller import library_miss
    (tmp_path / "cf.toml").write_text(CF)
    sh([sys.executable, "-m", "quadnmpc", "codegen", "--config", str(tmp_path / "cf.toml"), "--out",
        str(tmp_path / "generated"), "--allow-unstable"])
    (tmp_path / "build").mkdir()
    (tmp_path / "build" / "generated-from").write_text(f"{tmp_path / 'generated'}\n")  # as make build writes it
    monkeypatch.setenv("QUADNMPC_BUILD", str(tmp_path / "build"))
    cfg = load(tmp_path / "cf.toml")
    miss = library_miss("cf_proposed", cfg, {"cf_proposed": "an older digest"})
    assert miss is not None and miss.endswith(
        f"run `quadnmpc codegen --config {tmp_path / 'cf.toml'} --out {tmp_path / 'generated'} --allow-unstable` "
        f"and `quadnmpc build --generated {tmp_path / 'generated'} --out {tmp_path / 'build'}`")
