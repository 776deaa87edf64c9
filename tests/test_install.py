"""`make install`, consumed as PX4/ROS 2 (CMake) and plain Makefiles (pkg-config) would: the library
is installed from a copy of the build tree, the staged install is moved elsewhere (relocation), the
copy of the build tree is removed, and c_runtime/examples/consumer/ is built against what is left,
static and shared, and run. One version number throughout."""
from __future__ import annotations

import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

import quadnmpc

ROOT = Path(__file__).resolve().parents[1]
CONSUMER = ROOT / "c_runtime" / "examples" / "consumer"
# what `make build` made and the install takes from (a copy of it is installed and then removed)
BUILD_PARTS = ("obj", "lib", "include")


def header_version() -> str:
    """QN_VERSION and QN_VERSION_MAJOR.MINOR.PATCH of the public header, which must agree."""
    text = "\n".join(p.read_text() for p in sorted((ROOT / "c_runtime" / "include").glob("*.h")))
    string = re.search(r'^#define QN_VERSION "([^"]+)"', text, re.MULTILINE)
    parts = [re.search(rf"^#define QN_VERSION_{k} (\d+)", text, re.MULTILINE) for k in ("MAJOR", "MINOR", "PATCH")]
    assert string and all(parts), "the header defines QN_VERSION and QN_VERSION_MAJOR/MINOR/PATCH"
    assert string.group(1) == ".".join(p.group(1) for p in parts if p)
    return string.group(1)


def run(cmd: list[str], **kw: object) -> str:
    out = subprocess.run(cmd, capture_output=True, text=True, **kw)  # type: ignore[call-overload]
    assert out.returncode == 0, f"{' '.join(map(str, cmd))}\n{out.stdout}\n{out.stderr}"
    return out.stdout


@pytest.fixture(scope="module")
def prefix(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An install of quadnmpc at a prefix that is neither the build tree nor where it was staged."""
    if not (ROOT / "build" / "lib" / "libquadnmpc.a").exists():
        pytest.skip("no build/lib/libquadnmpc.a: run `make build` first (make test does)")
    tmp = tmp_path_factory.mktemp("install")
    build = tmp / "build"
    for part in BUILD_PARTS:
        shutil.copytree(ROOT / "build" / part, build / part, symlinks=True)  # keeps mtimes: no rebuild
    stage = tmp / "stage"
    run(["make", "-s", "--no-print-directory", "install", f"QN_BUILD={build}", f"DESTDIR={stage}",
         "PREFIX=/usr/local"], cwd=ROOT)
    moved = tmp / "elsewhere" / "prefix"
    shutil.move(str(stage / "usr" / "local"), str(moved))
    shutil.rmtree(build)
    shutil.rmtree(stage)
    return moved


def test_install_holds_no_build_paths(prefix: Path) -> None:
    lib = prefix / "lib"
    assert {p.name for p in lib.iterdir()} >= {
        "libquadnmpc.a", "libquadnmpc.so", "libquadnmpc.so.0", f"libquadnmpc.so.{header_version()}"}
    assert (prefix / "include" / "quadnmpc.h").exists() and (prefix / "include" / "qn_problem_paper_proposed.h").exists()
    for text_file in (lib / "pkgconfig" / "quadnmpc.pc", *sorted((lib / "cmake" / "quadnmpc").glob("*.cmake"))):
        text = text_file.read_text()
        assert str(ROOT) not in text and "/tmp" not in text, text_file
    pc = (lib / "pkgconfig" / "quadnmpc.pc").read_text()
    assert "prefix=${pcfiledir}/../.." in pc.splitlines()
    assert not re.search(r"^Libs.*rpath", pc, re.MULTILINE)
    dynamic = run(["readelf", "-d", str(lib / "libquadnmpc.so")])
    assert "RPATH" not in dynamic and "RUNPATH" not in dynamic


def expected_output() -> str:
    return f"quadnmpc {header_version()} ok\n"


@pytest.mark.parametrize("static", [False, True], ids=["shared", "static"])
def test_cmake_consumer(prefix: Path, tmp_path: Path, static: bool) -> None:
    """find_package(quadnmpc 0.1) with quadnmpc::quadnmpc or quadnmpc::quadnmpc_static."""
    build = tmp_path / "consumer"
    run(["cmake", "-S", str(CONSUMER), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}",
         f"-DQN_STATIC={'ON' if static else 'OFF'}"])
    run(["cmake", "--build", str(build)])
    exe = build / "consumer"
    assert run([str(exe)]) == expected_output()  # also checks the CMake package's version (consumer.c)
    linked = run(["ldd", str(exe)])
    if static:
        assert "libquadnmpc" not in linked
    else:
        assert f"libquadnmpc.so.0 => {prefix}/lib/" in linked


@pytest.mark.parametrize("static", [False, True], ids=["shared", "static"])
def test_pkgconfig_consumer(prefix: Path, tmp_path: Path, static: bool) -> None:
    """cc consumer.c $(pkg-config ...) from the relocated .pc; the shared one runs on LD_LIBRARY_PATH."""
    env = {**os.environ, "PKG_CONFIG_PATH": str(prefix / "lib" / "pkgconfig")}
    assert run(["pkg-config", "--modversion", "quadnmpc"], env=env).strip() == header_version()
    cflags = run(["pkg-config", "--cflags", "quadnmpc"], env=env).split()
    if static:  # the archive by name: with both in lib/, -lquadnmpc would pick the .so
        libs = [str(prefix / "lib" / "libquadnmpc.a") if f == "-lquadnmpc" else f
                for f in run(["pkg-config", "--static", "--libs", "quadnmpc"], env=env).split()]
    else:
        libs = run(["pkg-config", "--libs", "quadnmpc"], env=env).split()
    exe = tmp_path / "consumer"
    run(["cc", "-std=c99", "-Wall", "-Wextra", "-Werror", *cflags, str(CONSUMER / "consumer.c"), *libs, "-o", str(exe)])
    run_env = {**os.environ, "LD_LIBRARY_PATH": str(prefix / "lib")}
    assert run([str(exe)], env=run_env) == expected_output()
    linked = run(["ldd", str(exe)], env=run_env)
    assert ("libquadnmpc" not in linked) if static else (f"libquadnmpc.so.0 => {prefix}/lib/" in linked)


def test_one_version(prefix: Path) -> None:
    """The header, the library (through the Python binding; the consumers above check it too), the
    Python package, quadnmpc.pc and the CMake package carry one number."""
    from quadnmpc.pybind.controller import _load

    ffi, lib = _load()
    version = header_version()
    assert quadnmpc.__version__ == version == ffi.string(lib.qn_version()).decode()
    config_version = (prefix / "lib" / "cmake" / "quadnmpc" / "quadnmpcConfigVersion.cmake").read_text()
    assert f'set(PACKAGE_VERSION "{version}")' in config_version
    assert re.search(rf"^Version: {re.escape(version)}$", (prefix / "lib" / "pkgconfig" / "quadnmpc.pc").read_text(),
                     re.MULTILINE)
