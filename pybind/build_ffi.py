"""Build the cffi extension _ffi*.so (API mode) against BUILD/lib/libquadnmpc.so: into pybind/ for
the repository's build/, into BUILD/python/ for a library of one's own (`make build GENERATED=DIR
QN_BUILD=BUILD`, flown with QUADNMPC_BUILD=BUILD: library.py).

Run by `make build` (target `pybind`) as `build_ffi.py [BUILD]`, never at import time. The
declarations come from the public headers in BUILD/include after the C preprocessor: nothing is
retyped here.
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


def headers(include: Path) -> list[str]:
    """The firmware API, the generator contract (the bindings read descriptors) and every generated
    problem header, in a fixed order."""
    return ["quadnmpc.h", "quadnmpc_problem.h"] + sorted(p.name for p in include.glob("qn_problem_*.h"))


def preprocess(source: str, include: Path, *flags: str) -> str:
    cc = shutil.which("cc") or "gcc"
    out = subprocess.run([cc, "-E", "-P", *flags, f"-I{include}", "-DQN_EXPORT=", "-"],
                         input=source, capture_output=True, text=True, check=True)
    return out.stdout


def declarations(includes: str, include: Path) -> str:
    """The headers' declarations, plus their integer QN_ macros (gone after preprocessing)."""
    decls = preprocess(includes, include)
    # global variables (cffi treats a const global as a value it cannot take the address of)
    decls = re.sub(r"\bextern\s+const\s+qn_problem\b", "extern qn_problem", decls)
    macros = preprocess(includes, include, "-dM")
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


def main(argv: list[str]) -> int:
    build = Path(argv[0]).resolve() if argv else BUILD
    include, lib = build / "include", build / "lib"
    if not (lib / "libquadnmpc.so").exists() or not (include / "quadnmpc.h").exists():
        print(f"pybind/build_ffi.py: {lib / 'libquadnmpc.so'} is missing: run `make build`", file=sys.stderr)
        return 2
    includes = "".join(f'#include "{h}"\n' for h in headers(include))
    ffi = FFI()
    ffi.cdef(declarations(includes, include))
    ffi.set_source("_ffi", includes, include_dirs=[str(include)], library_dirs=[str(lib)],
                   libraries=["quadnmpc"], extra_compile_args=["-Wno-discarded-qualifiers"], extra_link_args=[f"-Wl,-rpath,{lib}"])
    out = HERE if build == BUILD.resolve() else build / "python"
    out.mkdir(parents=True, exist_ok=True)
    ffi.compile(tmpdir=str(out), verbose=False)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
