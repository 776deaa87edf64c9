"""The package outside the checkout: `make wheel` builds a wheel that bundles the C library, its
headers, the cffi extension, qn_hil_node and the shipped configs; installed into a fresh virtual
environment, every command works from a folder that is not the checkout, and writes only there.

The wheel is built and installed once per test session. The venv gets the wheel alone (pip
--no-deps); its dependencies are the checkout's .venv's (the same pins, constraints.txt), seen
through a path entry in a .pth file, so pip does not unpack a gigabyte of CasADi, SciPy and Dask
again: `pip check` proves they satisfy the wheel's requirements, and the checkout's own editable
install stays invisible (a path entry runs no .pth hook), which test_the_installed_package_is_not_the_checkout
checks module by module."""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest

from conftest import REPO

WHEELS = REPO / "build" / "wheel"


def version() -> str:
    header = (REPO / "c_runtime/include/quadnmpc.h").read_text()
    return re.search(r'^#define QN_VERSION "([^"]+)"', header, re.M).group(1)


@pytest.fixture(scope="session")
def wheel() -> Path:
    p = subprocess.run(["make", "-C", str(REPO), "--no-print-directory", "wheel"], capture_output=True, text=True)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    return max(WHEELS.glob(f"quadnmpc-{version()}-*.whl"), key=lambda p: p.stat().st_mtime)


def pip(python: Path, *args: str) -> subprocess.CompletedProcess:
    """The checkout's pip acting on another environment (pip --python)."""
    return subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "--disable-pip-version-check",
                           *args], capture_output=True, text=True, timeout=300)


@pytest.fixture(scope="session")
def venv(wheel: Path, tmp_path_factory) -> Path:
    env = tmp_path_factory.mktemp("venv") / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(env)], check=True)
    python = env / "bin" / "python"
    p = pip(python, "install", "-q", "--no-deps", str(wheel))
    assert p.returncode == 0, p.stderr[-2000:]
    site = Path(subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                               capture_output=True, text=True, check=True).stdout.strip())
    (site / "checkout-dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    return env


def test_the_dependencies_satisfy_the_wheel(venv):
    p = pip(venv / "bin" / "python", "check")
    assert p.returncode == 0 and "No broken requirements found" in p.stdout, p.stdout + p.stderr


@pytest.fixture()
def here(tmp_path: Path) -> Path:
    """A folder outside the checkout, the user's."""
    work = tmp_path / "work"
    work.mkdir()
    return work


def quadnmpc(venv: Path, cwd: Path, *args: str, timeout: float = 300,
             env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items()
             if k not in ("PYTHONPATH", "VIRTUAL_ENV", "QUADNMPC_BUILD", "MAKEFLAGS") and not k.startswith("QN_")}
    clean["PATH"] = f"{venv / 'bin'}:/usr/bin:/bin"
    return subprocess.run([str(venv / "bin" / "quadnmpc"), *args], cwd=cwd, env={**clean, **(env or {})},
                          capture_output=True, text=True, timeout=timeout)


def ok(p: subprocess.CompletedProcess) -> dict:
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout)


def test_the_wheel_bundles_the_c_side_and_the_configs(wheel: Path):
    names = set(zipfile.ZipFile(wheel).namelist())
    for needed in ("quadnmpc/pybind/lib/libquadnmpc.so.0", "quadnmpc/pybind/lib/libquadnmpc.a",
                   "quadnmpc/pybind/bin/qn_hil_node", "quadnmpc/pybind/include/quadnmpc.h",
                   "quadnmpc/codegen/configs/paper.toml", "quadnmpc/codegen/configs/campaigns/smoke.toml",
                   "quadnmpc/BUILD_COMMIT", "quadnmpc/pybind/source/Makefile",
                   "quadnmpc/pybind/source/c_runtime/build.mk", "quadnmpc/pybind/source/c_runtime/src/solve.c",
                   "quadnmpc/pybind/source/c_runtime/src/ipopt_clock.cpp",
                   "quadnmpc/pybind/source/c_runtime/include/quadnmpc_problem.h",
                   "quadnmpc/pybind/source/c_runtime/examples/qn_hil_node.c",
                   "quadnmpc/pybind/source/pybind/build_ffi.py"):
        assert needed in names, needed
    assert any(re.fullmatch(r"quadnmpc/pybind/_ffi\..*\.so", n) for n in names)
    assert "-linux_" in wheel.name or "manylinux" in wheel.name  # compiled code: a platform wheel


def test_the_installed_package_is_not_the_checkout(venv, here):
    """Every quadnmpc module a command imports, the extension and the shipped configs come from the venv."""
    p = subprocess.run([str(venv / "bin" / "python"), "-c",
                        "import sys, quadnmpc.cli, quadnmpc.pybind.controller, quadnmpc.pybind._ffi, "
                        "quadnmpc.codegen.config as c; print(c.DEFAULT_CONFIG); "
                        "print(*(m.__file__ for n, m in sys.modules.items() if n.split('.')[0] == 'quadnmpc' "
                        "and getattr(m, '__file__', None)))"], cwd=here, capture_output=True, text=True, check=True)
    paths = p.stdout.split()
    assert len(paths) > 10 and any("_ffi" in path for path in paths)
    for path in paths:
        assert path.startswith(str(venv)) and str(REPO) not in path, path


def test_certificate_run_log_and_hil_from_any_folder(venv, here):
    cert = ok(quadnmpc(venv, here, "certificate", "--json"))
    assert cert["horizon"] == 20 and cert["method"] == "paper"
    run = ok(quadnmpc(venv, here, "run", "--tmax", "1", "--json"))
    log = Path(run["log"])
    assert (here / log if not log.is_absolute() else log).is_file() and run["steps"] == 20
    assert (here / "logs").is_dir() and len(list((here / "logs").glob("*.mcap"))) == 1
    summary = ok(quadnmpc(venv, here, "log", "summary", run["log"], "--json"))
    assert summary["steps"] == 20 and summary["rms_mm"] == pytest.approx(run["rms_mm"])
    hil = ok(quadnmpc(venv, here, "hil", "--tmax", "1", "--json"))
    assert hil["steps"] == 20 and hil["lost"] == 0 and hil["node"] == "native"


def test_a_campaign_from_any_folder(venv, here):
    spec = here / "tiny.toml"
    spec.write_text('[campaign]\nname = "tiny"\ncontrollers = ["proposed"]\n[starts]\nlist = [[1.0, 0.0, 1.0]]\n'
                    '[stop]\ntmax = 1.0\nwindow = 0.5\n')
    out = ok(quadnmpc(venv, here, "campaign", "tiny.toml", "--workers", "1", "--json"))
    assert out["flown"] == 1 and out["failed"] == 0
    assert (here / "logs" / "campaigns" / "tiny" / "runs.parquet").is_file()


@pytest.fixture(scope="session")
def airframe(venv, tmp_path_factory) -> Path:
    """A user's folder with their own config (horizon 12) and its generated code, from the installed package."""
    work = tmp_path_factory.mktemp("airframe")
    (work / "mine.toml").write_text((REPO / "configs" / "paper.toml").read_text().replace("horizon = 20", "horizon = 12"))
    p = quadnmpc(venv, work, "codegen", "--config", "mine.toml", "--out", "gen")
    assert p.returncode == 0, p.stderr[-2000:]
    return work


def test_codegen_of_a_users_config_from_any_folder(airframe):
    names = {f.name for f in (airframe / "gen").iterdir()}
    assert {"manifest.json", "qn_problem_mine_proposed.c", "qn_gen_proposed_n12.c"} <= names
    assert not (REPO / "generated" / "qn_problem_mine_proposed.c").exists()


def test_build_and_fly_a_users_generated_folder(venv, airframe):
    """quadnmpc build: the wheel's C runtime sources and make rules make a library of the user's folder
    (nothing written into the venv or the checkout), and QUADNMPC_BUILD flies it, in C and over HIL."""
    before = sorted(p.name for p in (REPO / "build").iterdir())
    built = ok(quadnmpc(venv, airframe, "build", "--generated", "gen", "--out", "bld", "--json", timeout=900))
    assert built["variants"] == ["mine_proposed", "mine_terminal"] and Path(built["library"]).is_file()
    assert sorted(p.name for p in (REPO / "build").iterdir()) == before
    assert not list(venv.rglob("*.o")), "the build wrote into the installed package"
    own = {"QUADNMPC_BUILD": str(airframe / "bld")}
    run = ok(quadnmpc(venv, airframe, "run", "--config", "mine.toml", "--tmax", "1", "--json", env=own))
    assert run["steps"] == 20 and run["backend"] == "c"
    bundled = quadnmpc(venv, airframe, "run", "--config", "mine.toml", "--tmax", "1", "--json")
    assert bundled.returncode == 2 and "mine_proposed" in bundled.stderr  # the wheel's own library has no such variant
    hil = ok(quadnmpc(venv, airframe, "hil", "--config", "mine.toml", "--tmax", "1", "--json", env=own))
    assert hil["steps"] == 20 and hil["lost"] == 0


def test_build_refuses_a_folder_codegen_did_not_write(venv, here):
    p = quadnmpc(venv, here, "build", "--generated", "nowhere", "--out", "bld")
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "manifest.json: no such file" in p.stderr, p.stderr
    assert not (here / "bld").exists()
