"""Which built C library the Python side flies: the repository's build/ (its extension in pybind/),
or a library of one's own, `make build GENERATED=DIR QN_BUILD=BUILD`, named by QUADNMPC_BUILD=BUILD
(its extension in BUILD/python/, its HIL node in BUILD/bin/). One place, read by the C backend and
the HIL node."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import os
from pathlib import Path
from types import ModuleType

BUILD_ENV = "QUADNMPC_BUILD"
REPO_BUILD = Path(__file__).resolve().parent.parent / "build"


def build_dir() -> Path:
    """The build folder in use: $QUADNMPC_BUILD, else the repository's build/."""
    return Path(os.environ.get(BUILD_ENV) or REPO_BUILD)


def generated_dir() -> Path:
    """The generated folder the build in use was made from (make build writes it to
    BUILD/generated-from), else the repository's generated/."""
    try:
        return Path((build_dir() / "generated-from").read_text().strip())
    except OSError:
        return REPO_BUILD.parent / "generated"


def own_build() -> bool:
    return build_dir().resolve() != REPO_BUILD.resolve()


def load_extension() -> ModuleType:
    """The cffi extension of the build in use; ImportError when it is not built."""
    if not own_build():
        from . import _ffi  # type: ignore[attr-defined]
        return _ffi
    folder = build_dir() / "python"
    found = [folder / f"_ffi{s}" for s in importlib.machinery.EXTENSION_SUFFIXES if (folder / f"_ffi{s}").exists()]
    if not found:
        raise ImportError(f"no _ffi extension in {folder} ({BUILD_ENV}={build_dir()}): "
                          f"run `make build GENERATED=... QN_BUILD={build_dir()}`")
    spec = importlib.util.spec_from_file_location(f"{__package__}._ffi", found[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
