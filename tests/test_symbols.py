"""Only the documented API, the problem descriptors and Ipopt's two clocks (the library's own, on
purpose) are global in libquadnmpc, static and shared: a firmware that links its own CasADi code (or
anything else) cannot clash with ours."""
from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from conftest import BUILD, ensure_built

REPO = Path(__file__).resolve().parent.parent
ensure_built()
pytestmark = pytest.mark.skipif(shutil.which("nm") is None, reason="binutils' nm is not installed")


# Ipopt::CpuTime() and Ipopt::SysTime(), which the library supplies in place of Ipopt's own
# (c_runtime/src/ipopt_clock.cpp; docs/c_runtime.md, "Ipopt's clocks")
IPOPT_CLOCKS = {"_ZN5Ipopt7CpuTimeEv", "_ZN5Ipopt7SysTimeEv"}


def documented() -> set[str]:
    """The functions quadnmpc.h exports, the descriptor of every generated variant and Ipopt's clocks."""
    header = (REPO / "c_runtime/include/quadnmpc.h").read_text()
    api = set(re.findall(r"^QN_EXPORT\b[^;]*?\b(qn_\w+)\s*\(", header, flags=re.M | re.S))
    manifest = json.loads((REPO / "generated/manifest.json").read_text())
    return api | {v["symbol"] for v in manifest["variants"]} | IPOPT_CLOCKS


def global_symbols(*nm_args: str, nm: str = "nm") -> set[str]:
    out = subprocess.run([nm, "--defined-only", "--format=posix", *nm_args], capture_output=True,
                         text=True, check=True).stdout
    # posix format: "name type value size"; archive members start with "lib.a[member.o]:"
    return {line.split()[0] for line in out.splitlines()
            if line and not line.endswith(":") and line.split()[1] in "TDRBVWGSC"}


def test_the_api_is_what_the_header_declares() -> None:
    api = documented()
    assert {"qn_solve", "qn_set_weights", "qn_set_lock", "qn_status_has_input", "qn_problem_paper_proposed"} <= api


def test_static_library_exports_only_the_api() -> None:
    assert global_symbols("-g", str(BUILD / "lib/libquadnmpc.a")) == documented()


def test_shared_library_exports_only_the_api() -> None:
    assert global_symbols("-D", str(BUILD / "lib/libquadnmpc.so")) == documented()


AARCH64_LIB = BUILD / "aarch64" / "lib" / "libquadnmpc.a"


@pytest.mark.skipif(not AARCH64_LIB.exists() or shutil.which("aarch64-linux-gnu-nm") is None,
                    reason="no aarch64 build (make cross ARCH=aarch64)")
def test_cross_built_static_library_exports_only_the_api() -> None:
    assert global_symbols("-g", str(AARCH64_LIB), nm="aarch64-linux-gnu-nm") == documented()
