"""Which built C library the Python side flies: the package's own (its cffi extension beside this
file: `make build` in the checkout, or a wheel), or a library of one's own, `make build
GENERATED=DIR QN_BUILD=BUILD`, named by QUADNMPC_BUILD=BUILD (its extension in BUILD/python/, its
HIL node in BUILD/bin/). One place, read by the C backend, the HIL node and the up-front checks."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import os
from pathlib import Path
from types import ModuleType

BUILD_ENV = "QUADNMPC_BUILD"


def build_dir() -> Path | None:
    """$QUADNMPC_BUILD (absolute), or None for the package's own library."""
    own = os.environ.get(BUILD_ENV)
    return Path(own).resolve() if own else None


def generated_dir() -> Path | None:
    """The generated folder $QUADNMPC_BUILD was made from (make build writes BUILD/generated-from)."""
    build = build_dir()
    try:
        return Path((build / "generated-from").read_text().strip()) if build else None
    except OSError:
        return None


def load_extension() -> ModuleType:
    """The cffi extension of the library in use; ImportError when it is not built."""
    build = build_dir()
    if build is None:
        from . import _ffi  # type: ignore[attr-defined]
        return _ffi
    folder = build / "python"
    found = [folder / f"_ffi{s}" for s in importlib.machinery.EXTENSION_SUFFIXES if (folder / f"_ffi{s}").exists()]
    if not found:
        raise ImportError(f"no _ffi extension in {folder} ({BUILD_ENV}={build}): "
                          f"run `quadnmpc build --generated DIR --out {build}`")
    spec = importlib.util.spec_from_file_location(f"{__package__}._ffi", found[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
