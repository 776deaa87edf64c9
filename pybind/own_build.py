"""A library of one's own from a generated folder (`quadnmpc codegen --out DIR`), built by the C
runtime's own make rules (c_runtime/build.mk, `make build GENERATED=DIR QN_BUILD=OUT`) from the
sources this package carries: a wheel bundles them in quadnmpc/pybind/source/ (setup.py), a checkout
is its own source. Flown with QUADNMPC_BUILD=OUT (library.py). Needs make, cc, c++ and the Debian
packages the runtime links (Ipopt, SuiteSparse)."""
from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
BUILD_RULES = Path("c_runtime") / "build.mk"
TOOLS = ("make", "cc", "c++")
MAKE_STOPPED = re.compile(r"make(\[\d+\])?: \*\*\* ")  # make's own "*** [target] Error 2": says no why
# A header or library the compiler or linker did not find, and the Debian package that carries it
# (Ipopt's: its headers Ip*.h, coin/, libipopt and the MUMPS/LAPACK/BLAS its ipopt.pc names).
NOT_FOUND = re.compile(r"fatal error: (\S+): No such file|cannot find -l(\w+)")
PACKAGES = ((re.compile(r"^(Ip|coin/|ipopt|dmumps|mumps)"), "coinor-libipopt-dev"),
            (re.compile(r"^(amd|ldl|suitesparse/|SuiteSparse)"), "libsuitesparse-dev"),
            (re.compile(r"^(lapack|blas)"), "liblapack-dev libblas-dev"))


class BuildError(ValueError):
    """A build that cannot start or did not finish; the message is one line."""


def runtime_source() -> Path:
    """The folder holding c_runtime/ and pybind/build_ffi.py: the wheel's bundled copy, or the
    checkout this package runs from (an editable install)."""
    for root in (HERE / "source", HERE.parent):
        if (root / BUILD_RULES).is_file() and (root / "Makefile").is_file():
            return root
    raise BuildError(f"no C runtime sources beside {HERE} (neither a wheel's source/ nor a checkout)")


def variants(generated: Path) -> list[str]:
    """The variants a generated folder describes (its manifest.json), checked before anything builds."""
    manifest = generated / "manifest.json"
    try:
        found = [v["name"] for v in json.loads(manifest.read_text())["variants"]]
    except OSError:
        raise BuildError(f"{manifest}: no such file (make the folder with `quadnmpc codegen --config F "
                         f"--out {generated}`)") from None
    except (ValueError, KeyError, TypeError):
        raise BuildError(f"{manifest}: not a manifest of `quadnmpc codegen`") from None
    return sorted(found)


def build(generated: Path, out: Path, jobs: int = 2, allow_unstable: bool = False) -> list[str]:
    """make build GENERATED=generated QN_BUILD=out with this Python (which first regenerates a config
    edited since `generated` was written); the variants built."""
    generated, out = generated.resolve(), out.resolve()
    built = variants(generated)
    missing = [t for t in TOOLS if shutil.which(t) is None]
    if missing:
        raise BuildError(f"{', '.join(missing)} not found: the build needs make, cc and c++ (Debian: build-essential)")
    source = runtime_source()
    if out == source or source in out.parents:
        raise BuildError(f"--out {out}: inside the package's sources; choose a folder of your own")
    cmd = ["make", "-C", str(source), "--no-print-directory", f"-j{jobs}", "build", f"GENERATED={generated}",
           f"QN_BUILD={out}", f"QN_PYTHON={sys.executable}"]
    if allow_unstable:
        cmd.append("QN_CODEGEN_FLAGS=--allow-unstable")
    env = {k: v for k, v in os.environ.items() if k not in ("MAKEFLAGS", "MFLAGS")}
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    if p.returncode != 0:
        raise BuildError(failure(p.returncode, p.stderr))
    return built


def failure(code: int, stderr: str) -> str:
    """The one line that says why make failed: a refusal of quadnmpc's own (the codegen that
    regenerates an edited config), else the first compile or link error, naming the Debian package
    only for a header or library not found."""
    lines = [line.strip() for line in stderr.splitlines() if line.strip()]
    own = [line for line in lines if line.startswith("quadnmpc: error: ")]
    if own:
        return own[-1].removeprefix("quadnmpc: error: ")
    said = [line for line in lines if not MAKE_STOPPED.match(line)] or lines or ["no message"]
    why = next((line for line in said if "error:" in line or "cannot find" in line), said[-1])
    missing = [m.group(1) or m.group(2) for m in map(NOT_FOUND.search, lines) if m]
    packages = sorted({pkg for name in missing for pattern, pkg in PACKAGES if pattern.match(name)})
    needs = f" (install Debian's {' '.join(packages)})" if packages else ""
    return f"make failed (exit {code}): {why}{needs}"
