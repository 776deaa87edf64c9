"""Ipopt's clocks (c_runtime/src/ipopt_clock.cpp; docs/c_runtime.md, "Ipopt's clocks"): wherever the
library is linked, Debian Ipopt 3.11's CpuTime and SysTime (a getrusage system call each, ~260 a
solve) are the library's cheap ones, and no other Ipopt's.

- c_runtime/tests/test_clock.c: closed loops of qn_solve make no getrusage call (the static library
  in an executable), and max_cpu_time still ends a solve, on the thread CPU clock and without one.
- The programs that link the static library and the shared library export both clocks (libipopt's
  PLT binds to the first definition in the process's lookup order).
- The cffi module, which Python loads RTLD_LOCAL: its solves make no getrusage call (a counting
  LD_PRELOAD shim compiled here), Debian's libipopt binds the clocks to libquadnmpc, CasADi's own
  Ipopt 3.14 in the same process keeps its own (the loader's LD_DEBUG=bindings), and the casadi
  backend solves exactly as in a process without the C library."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import BUILD, REPO, ensure_built

CLOCKS = ("_ZN5Ipopt7CpuTimeEv", "_ZN5Ipopt7SysTimeEv")

SHIM = r"""
#define _DEFAULT_SOURCE
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
long qn_test_getrusage_calls;
int getrusage(int who, struct rusage *usage)
{
    ++qn_test_getrusage_calls;
    return (int)syscall(SYS_getrusage, who, usage);
}
"""

# Cold solves of paper_proposed from a few states by the C library (with "c") and the casadi backend;
# the getrusage calls of each C solve, and of one resource.getrusage (the shim is live).
PROBE = r"""
import ctypes, dataclasses, json, resource, sys
import numpy as np
from quadnmpc.codegen.config import DEFAULT_CONFIG, load
from quadnmpc.codegen.reference import CasadiController
calls = ctypes.c_long.in_dll(ctypes.CDLL(None), "qn_test_getrusage_calls")
cfg = load(DEFAULT_CONFIG)
cfg = cfg.replace(solver=dataclasses.replace(cfg.solver, max_cpu_time=10.0))
xr = np.array([0.0, 0.0, 1.0, 0, 0, 0, 0, 0])
xs = [np.array([2.0, 1.0, 2.0, 0, 0, 0, 0, 0]), np.array([0.5, -0.3, 1.2, 1.0, -0.5, 0.3, 0.2, -0.1]),
      np.array([-1.0, 2.0, 0.5, -2.0, 0.0, 1.5, -0.4, 0.3])]
out = {}
n0 = calls.value
resource.getrusage(resource.RUSAGE_SELF)
out["shim_counts"] = calls.value - n0
def solves(ctl):
    rows = []
    for x in xs:
        ctl.reset()
        n0 = calls.value
        r = ctl.solve(x, xr)
        rows.append({"getrusage": calls.value - n0, "status": r.status, "iterations": r.iterations,
                     "u": [float(v).hex() for v in r.u]})
    return rows
if sys.argv[1] == "c":
    from quadnmpc.pybind.controller import CController
    out["c"] = solves(CController(cfg, "proposed"))
out["casadi"] = solves(CasadiController(cfg, "proposed"))
print(json.dumps(out))
"""

BINDING = re.compile(r"binding file (\S+) \[\d+\] to (\S+) \[\d+\]: normal symbol `(_ZN5Ipopt7(?:Cpu|Sys)TimeEv)'")


def exported_clocks(path: Path) -> set[str]:
    out = subprocess.run(["nm", "-D", "--defined-only", str(path)], capture_output=True, text=True, check=True)
    return {line.split()[-1] for line in out.stdout.splitlines()} & set(CLOCKS)


def make(*targets: str) -> None:
    subprocess.run(["make", "-C", str(REPO), "--no-print-directory", *targets], check=True,
                   stdout=subprocess.DEVNULL)


def test_c_solves_make_no_getrusage_call_and_keep_the_cpu_budget() -> None:
    make("qn-lib", "build/bin/test_clock")
    r = subprocess.run([str(BUILD / "bin" / "test_clock")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stdout.splitlines() == ["ok no_getrusage_per_solve", "ok one_cpu_clock_read_per_solve",
                                     "ok cpu_budget_on_the_thread_clock", "ok cpu_budget_without_a_thread_clock",
                                     "PASS"]


@pytest.mark.skipif(shutil.which("nm") is None, reason="no nm (binutils)")
@pytest.mark.parametrize("path", ["bin/firmware_point_stabilisation", "bin/qn_hil_node", "lib/libquadnmpc.so.0"])
def test_what_links_the_library_exports_the_clocks(path: str) -> None:
    make("build/" + path)
    assert exported_clocks(BUILD / path) == set(CLOCKS)


def probe(tmp_path: Path, shim: Path, with_c: bool) -> tuple[dict, list[tuple[str, str, str]]]:
    debug = tmp_path / ("ld-c" if with_c else "ld-casadi")
    env = {**os.environ, "LD_PRELOAD": str(shim), "LD_DEBUG": "bindings", "LD_DEBUG_OUTPUT": str(debug)}
    r = subprocess.run([sys.executable, "-c", PROBE, "c" if with_c else "casadi"], capture_output=True, text=True,
                       env=env, cwd=tmp_path, timeout=600)
    assert r.returncode == 0, r.stderr[-3000:]
    bindings = [m.groups() for f in tmp_path.glob(debug.name + ".*") for m in BINDING.finditer(f.read_text())]
    return json.loads(r.stdout), bindings


def test_the_cffi_module_binds_ipopt_to_its_clocks_and_casadi_keeps_its_own(tmp_path: Path) -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler for the getrusage-counting shim")
    ensure_built()
    shim = tmp_path / "count_getrusage.so"
    subprocess.run([cc, "-shared", "-fPIC", "-O2", "-x", "c", "-", "-o", str(shim)], input=SHIM, text=True, check=True)
    with_c, bindings = probe(tmp_path, shim, True)
    alone, _ = probe(tmp_path, shim, False)
    assert with_c["shim_counts"] == 1
    assert [row["status"] for row in with_c["c"]] == ["ok"] * 3
    assert [row["getrusage"] for row in with_c["c"]] == [0, 0, 0]
    debian = {(sym, Path(to).name.split(".so")[0]) for frm, to, sym in bindings if Path(frm).name == "libipopt.so.1"}
    assert debian == {(sym, "libquadnmpc") for sym in CLOCKS}, bindings
    casadi = {(sym, frm == to) for frm, to, sym in bindings if "casadi" in frm}
    assert ("_ZN5Ipopt7CpuTimeEv", True) in casadi and all(own for _, own in casadi), bindings
    assert with_c["casadi"] == alone["casadi"]
