"""Build the cffi extension _ffi*.so (API mode) against a build of libquadnmpc: BUILD/lib/libquadnmpc.so
and the headers in BUILD/include.

    python pybind/build_ffi.py --build DIR [--out DIR] [--rpath PATH]

Run by `make build` (target `pybind`: the extension beside this file, finding BUILD/lib) and by a
wheel build (setup.py: --rpath '$ORIGIN/lib', the library bundled beside the extension), never at
import time. The declarations come from the public headers after the C preprocessor: nothing is
retyped here.
"""
from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
from pathlib import Path

from cffi import FFI


def headers(include: Path) -> list[str]:
    """The firmware API, the generator contract (the bindings read descriptors) and every generated
    problem header, in a fixed order."""
    return ["quadnmpc.h", "quadnmpc_problem.h"] + sorted(p.name for p in include.glob("qn_problem_*.h"))


def preprocess(source: str, include: Path, *flags: str, line_markers: bool = False) -> str:
    cc = shutil.which("cc") or "gcc"
    out = subprocess.run([cc, "-E", *([] if line_markers else ["-P"]), *flags, f"-I{include}", "-DQN_EXPORT=", "-"],
                         input=source, capture_output=True, text=True, check=True)
    return out.stdout


def own_lines(preprocessed: str, include: Path) -> str:
    """The lines that come from the headers in `include`, by the preprocessor's line markers: the
    system headers they include (<stddef.h> for size_t, whose max_align_t cffi cannot parse) are
    cffi's own types."""
    keep, out = False, []
    for line in preprocessed.splitlines():
        marker = re.match(r'^# \d+ "(.*?)"', line)
        if marker:
            keep = Path(marker.group(1)).parent == include
        elif keep and line.strip():
            out.append(line)
    return "\n".join(out) + "\n"


def declarations(includes: str, include: Path) -> str:
    """The headers' declarations, plus their integer QN_ macros (gone after preprocessing)."""
    decls = own_lines(preprocess(includes, include, line_markers=True), include)
    # global variables (cffi treats a const global as a value it cannot take the address of)
    decls = re.sub(r"\bextern\s+const\s+qn_problem\b", "extern qn_problem", decls)
    macros = preprocess(includes, include, "-dM")
    consts = [f"#define {name} {value}" for name, value in
              re.findall(r"^#define (QN_\w+) (-?\d+)$", macros, flags=re.M)]
    return decls + "\n" + "\n".join(sorted(consts)) + "\n"


def build(build_dir: Path, out: Path, rpath: str) -> None:
    include, lib = build_dir / "include", build_dir / "lib"
    includes = "".join(f'#include "{h}"\n' for h in headers(include))
    ffi = FFI()
    ffi.cdef(declarations(includes, include))
    ffi.set_source("_ffi", includes, include_dirs=[str(include)], library_dirs=[str(lib)],
                   libraries=["quadnmpc"], extra_compile_args=["-Wno-discarded-qualifiers"],
                   extra_link_args=[f"-Wl,-rpath,{rpath}"])
    ffi.compile(tmpdir=str(out), verbose=False)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--build", type=Path, required=True, help="the build: lib/libquadnmpc.so, include/")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent,
                    help="where _ffi*.so goes (default: beside this file)")
    ap.add_argument("--rpath", help="where the extension finds libquadnmpc.so.0 (default: BUILD/lib)")
    args = ap.parse_args(argv)
    build_dir = args.build.resolve()
    if not (build_dir / "lib" / "libquadnmpc.so").exists() or not (build_dir / "include" / "quadnmpc.h").exists():
        print(f"build_ffi.py: {build_dir}/lib/libquadnmpc.so is missing: run `make build`", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    build(build_dir, args.out, args.rpath or str(build_dir / "lib"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
