"""The aarch64 build under qemu-aarch64 (make test-aarch64; docs/onboard.md): the C tests pass, and the
firmware example's closed loops of both paper variants fly the native loops' inputs.

Runs when the cross toolchain, qemu-aarch64 and the arm64 sysroot are on this machine (`make cross
ARCH=aarch64` made them); `make test` does not download the sysroot, so elsewhere this module is
skipped, except under `make test-aarch64` (QN_AARCH64_REQUIRED=1), where a missing piece fails."""
from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BUILD = ROOT / "build" / "aarch64"
_spec = importlib.util.spec_from_file_location("closed_loop", ROOT / "c_runtime" / "cross" / "closed_loop.py")
assert _spec and _spec.loader
closed_loop = importlib.util.module_from_spec(_spec)
sys.modules["closed_loop"] = closed_loop  # its dataclass looks itself up there
_spec.loader.exec_module(closed_loop)

# |u_aarch64 - u_native|, every step and input: both loops solve every step to Ipopt's tol (the
# budget is out of reach), and what differs (arm64 BLAS/MUMPS/gfortran built with fused multiply-add,
# glibc's libm per architecture) moves the inputs by ~1e-11 at most (measured; the example prints 9
# significant digits). 1e-6 is far below what the vehicle feels and far above rounding.
INPUT_TOLERANCE = 1e-6


def _missing() -> str | None:
    for tool in ("aarch64-linux-gnu-gcc", "qemu-aarch64"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (make cross ARCH=aarch64 installs it)"
    if not (BUILD / "sysroot" / ".complete").exists():
        return f"no arm64 sysroot at {BUILD / 'sysroot'} (make cross ARCH=aarch64 downloads it once)"
    if not closed_loop.NATIVE_EXAMPLE.exists():
        return "no native firmware example (make build)"
    return None


@pytest.fixture(scope="module")
def qemu() -> list[str]:
    """The command prefix that runs an aarch64 binary; the cross build is brought up to date first
    (offline: the sysroot is there)."""
    missing = _missing()
    if missing:
        if os.environ.get("QN_AARCH64_REQUIRED") == "1":
            pytest.fail(missing)
        pytest.skip(missing)
    out = subprocess.run(["make", "-s", "--no-print-directory", "cross", "ARCH=aarch64"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stdout + out.stderr
    return closed_loop.qemu_command(BUILD)


@pytest.mark.parametrize("name", ["test_runtime", "test_kkt_ldl", "test_clock", "test_ipopt_options"])
def test_c_tests_under_qemu(qemu: list[str], name: str) -> None:
    """The C test suite, built for aarch64 (10 s solve budgets: emulation meets them)."""
    out = subprocess.run([*qemu, str(BUILD / "bin" / name)], cwd=BUILD, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "FAIL" not in out.stdout


@pytest.mark.parametrize("start", closed_loop.STARTS, ids=lambda s: "start" + "_".join(map(str, s)))
@pytest.mark.parametrize("variant", closed_loop.VARIANTS)
def test_closed_loop_matches_native(qemu: list[str], variant: str, start: tuple[float, float, float]) -> None:
    native = closed_loop.fly([str(closed_loop.NATIVE_EXAMPLE)], variant, start)
    target = closed_loop.fly([*qemu, str(BUILD / "bin" / "firmware_point_stabilisation")], variant, start)
    assert native.returncode == 0 and target.returncode == 0, "both loops converge"
    assert set(native.statuses) == {"ok"} and set(target.statuses) == {"ok"}, "every step solved"
    assert len(target.inputs) == len(native.inputs), "the same number of steps to converge"
    assert closed_loop.max_input_difference(native, target) <= INPUT_TOLERANCE


def test_installed_aarch64_consumed_by_cmake_and_pkgconfig(qemu: list[str], tmp_path: Path) -> None:
    """make install ARCH=aarch64, moved elsewhere; the consumer cross-built with CMake (static) and
    pkg-config (shared) against it and the sysroot's Ipopt (build/aarch64/lib/pkgconfig/ipopt.pc), run
    under qemu."""
    from test_install import CONSUMER, header_version, run  # the native install test's helpers

    run(["make", "-s", "--no-print-directory", "install", "ARCH=aarch64", f"DESTDIR={tmp_path / 'stage'}",
         "PREFIX=/opt/quadnmpc"], cwd=ROOT)
    prefix = tmp_path / "moved"
    shutil.move(str(tmp_path / "stage" / "opt" / "quadnmpc"), str(prefix))
    sysroot = BUILD / "sysroot"
    link = [f"-L{sysroot}/usr/lib/aarch64-linux-gnu",
            f"-Wl,-rpath-link,{sysroot}/usr/lib/aarch64-linux-gnu:{sysroot}/usr/lib:{sysroot}/lib/aarch64-linux-gnu"]
    env = {**os.environ, "PKG_CONFIG_LIBDIR": f"{prefix}/lib/pkgconfig:{BUILD}/lib/pkgconfig"}
    expected = f"quadnmpc {header_version()} ok\n"

    build = tmp_path / "cmake"
    run(["cmake", "-S", str(CONSUMER), "-B", str(build), f"-DCMAKE_PREFIX_PATH={prefix}", "-DQN_STATIC=ON",
         "-DCMAKE_SYSTEM_NAME=Linux", "-DCMAKE_SYSTEM_PROCESSOR=aarch64", "-DCMAKE_C_COMPILER=aarch64-linux-gnu-gcc",
         f"-DCMAKE_EXE_LINKER_FLAGS={' '.join(link)}"], env=env)
    run(["cmake", "--build", str(build)], env=env)
    assert run([*qemu, str(build / "consumer")]) == expected

    exe = tmp_path / "consumer_shared"
    flags = run(["pkg-config", "--cflags", "--libs", "quadnmpc"], env=env).split()
    run(["aarch64-linux-gnu-gcc", "-std=c99", "-Wall", "-Wextra", "-Werror", str(CONSUMER / "consumer.c"), *flags,
         *link, "-o", str(exe)])
    assert run([*qemu, str(exe)], env={**os.environ, "LD_LIBRARY_PATH": str(prefix / "lib")}) == expected
