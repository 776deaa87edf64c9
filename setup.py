"""The package's version is the C library's: QN_VERSION in the public header (one number for the
library, its header, quadnmpc.pc, the CMake package and this package). A wheel (`make wheel`, or
`pip wheel .`) also bundles what the checkout builds with make: the C library, its headers, the
cffi extension and qn_hil_node (in quadnmpc/pybind/), the commit it was built from, and the C
runtime's sources with its make rules (quadnmpc/pybind/source/: `quadnmpc build` makes a library
of a user's generated folder from them). Everything else is in pyproject.toml."""
import pathlib
import re
import shutil
import subprocess
import sys

from setuptools import Distribution, setup
from setuptools.command.build_py import build_py

ROOT = pathlib.Path(__file__).resolve().parent
BUILD = ROOT / "build"
# The build outputs a wheel carries, and where inside quadnmpc/pybind/ they go.
BUNDLE = {"lib": ["lib/libquadnmpc.a"], "bin": ["bin/qn_hil_node"], "include": ["include/*.h"]}
# What `make build GENERATED=DIR QN_BUILD=OUT` reads besides DIR (c_runtime/build.mk), copied into
# quadnmpc/pybind/source/ as the checkout lays them out, beside a Makefile that includes build.mk.
SOURCES = ["c_runtime/build.mk", "c_runtime/quadnmpc.pc.in", "c_runtime/src/*", "c_runtime/include/*.h",
           "c_runtime/examples/qn_hil_*", "c_runtime/examples/firmware_point_stabilisation.c", "pybind/build_ffi.py"]


def qn_version() -> str:
    """QN_VERSION from c_runtime/include/*.h (as c_runtime/build.mk reads it)."""
    for header in sorted(ROOT.glob("c_runtime/include/*.h")):
        found = re.search(r'^#define QN_VERSION "([^"]+)"', header.read_text(), re.MULTILINE)
        if found:
            return found.group(1)
    raise RuntimeError("no #define QN_VERSION in c_runtime/include/*.h")


def git_commit() -> str:
    out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "HEAD"], capture_output=True, text=True)
    return out.stdout.strip() if out.returncode == 0 else "unknown"


class BuildWithLibrary(build_py):
    """build_py, plus (for a wheel, not an editable install) the C side: make builds the library
    and the node in build/ (incrementally), and they are copied into the package with an extension
    that finds the library beside itself ($ORIGIN/lib)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            return
        subprocess.run(["make", "-C", str(ROOT), "--no-print-directory", "qn-lib", "build/bin/qn_hil_node"],
                       check=True)
        pkg = pathlib.Path(self.build_lib) / "quadnmpc"
        dest = pkg / "pybind"
        for folder, patterns in BUNDLE.items():
            (dest / folder).mkdir(parents=True, exist_ok=True)
            for pattern in patterns:
                for f in sorted(BUILD.glob(pattern)):
                    shutil.copy2(f, dest / folder / f.name)
        soname = next(BUILD.glob("lib/libquadnmpc.so.*.*"))  # the real file; the extension needs its soname
        shutil.copy2(soname, dest / "lib" / "libquadnmpc.so.0")
        subprocess.run([sys.executable, str(ROOT / "pybind" / "build_ffi.py"),
                        "--build", str(BUILD), "--out", str(dest), "--rpath", "$ORIGIN/lib"], check=True)
        for scratch in ("_ffi.c", "_ffi.o"):  # cffi's intermediate files
            (dest / scratch).unlink(missing_ok=True)
        (pkg / "BUILD_COMMIT").write_text(git_commit() + "\n")
        source = dest / "source"
        for pattern in SOURCES:
            for f in sorted(ROOT.glob(pattern)):
                (source / f.parent.relative_to(ROOT)).mkdir(parents=True, exist_ok=True)
                shutil.copy2(f, source / f.relative_to(ROOT))
        (source / "Makefile").write_text("# the C runtime's make rules (quadnmpc build)\ninclude c_runtime/build.mk\n")


class BinaryDistribution(Distribution):
    """The wheel holds compiled code: tag it for this platform and Python."""

    def has_ext_modules(self) -> bool:
        return True


# build/python: setuptools' own build tree, apart from make's build/lib (the C library)
setup(version=qn_version(), cmdclass={"build_py": BuildWithLibrary}, distclass=BinaryDistribution,
      options={"build": {"build_base": "build/python"}})
