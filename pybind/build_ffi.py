"""Build the cffi extension pybind/_ffi*.so (API mode) against build/lib/libquadnmpc.so.

Run by `make build` (target `pybind`), never at import time. The declarations come from the
public headers in build/include after the C preprocessor: nothing is retyped here.
"""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

from cffi import FFI

HERE = Path(__file__).resolve().parent
REPO = HERE.parent
BUILD = REPO / "build"
INCLUDE = BUILD / "include"
LIB = BUILD / "lib"


def headers() -> list[str]:
    """The firmware API, the generator contract (the bindings read descriptors) and every generated
    problem header, in a fixed order."""
    return ["quadnmpc.h", "quadnmpc_problem.h"] + sorted(p.name for p in INCLUDE.glob("qn_problem_*.h"))


def preprocess(source: str, *flags: str) -> str:
    cc = shutil.which("cc") or "gcc"
    out = subprocess.run([cc, "-E", "-P", *flags, f"-I{INCLUDE}", "-DQN_EXPORT=", "-"],
                         input=source, capture_output=True, text=True, check=True)
    return out.stdout


def declarations(includes: str) -> str:
    """The headers' declarations, plus their integer QN_ macros (gone after preprocessing)."""
    decls = preprocess(includes)
    # global variables (cffi treats a const global as a value it cannot take the address of)
    decls = re.sub(r"\bextern\s+const\s+qn_problem\b", "extern qn_problem", decls)
    macros = preprocess(includes, "-dM")
    consts = [f"#define {name} {value}" for name, value in
              re.findall(r"^#define (QN_\w+) (-?\d+)$", macros, flags=re.M)]
    return decls + "\n" + "\n".join(sorted(consts)) + "\n"


def ensure_built() -> None:
    """For tests: build the library and this extension with make when the extension is missing."""
    try:
        from . import _ffi  # noqa: F401  # type: ignore[attr-defined]
    except ImportError:
        subprocess.run(["make", "-C", str(REPO), "--no-print-directory", "qn-lib", "pybind"], check=True,
                       stdout=subprocess.DEVNULL)


def main() -> int:
    if not (LIB / "libquadnmpc.so").exists() or not (INCLUDE / "quadnmpc.h").exists():
        print("pybind/build_ffi.py: build/lib/libquadnmpc.so is missing: run `make build`", file=sys.stderr)
        return 2
    includes = "".join(f'#include "{h}"\n' for h in headers())
    ffi = FFI()
    ffi.cdef(declarations(includes))
    ffi.set_source("_ffi", includes, include_dirs=[str(INCLUDE)], library_dirs=[str(LIB)],
                   libraries=["quadnmpc"], extra_compile_args=["-Wno-discarded-qualifiers"], extra_link_args=[f"-Wl,-rpath,{LIB}"])
    ffi.compile(tmpdir=str(HERE), verbose=False)
    return 0


if __name__ == "__main__":
    sys.exit(main())
