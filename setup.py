"""The Python package's version is the C library's: QN_VERSION in the public header (one number for
the library, its header, quadnmpc.pc, the CMake package and this package). Everything else is in
pyproject.toml."""
import pathlib
import re

from setuptools import setup


def qn_version() -> str:
    """QN_VERSION from c_runtime/include/*.h (as c_runtime/build.mk reads it)."""
    for header in sorted(pathlib.Path(__file__).parent.glob("c_runtime/include/*.h")):
        found = re.search(r'^#define QN_VERSION "([^"]+)"', header.read_text(), re.MULTILINE)
        if found:
            return found.group(1)
    raise RuntimeError("no #define QN_VERSION in c_runtime/include/*.h")


setup(version=qn_version())
