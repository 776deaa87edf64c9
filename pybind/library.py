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


def own_checkout() -> Path | None:
    """The checkout whose `make build` made the package's own library (an editable install: the
    extension beside this file, build/generated-from beside pybind/), else None (a wheel)."""
    root = Path(__file__).resolve().parent.parent
    return root if (root / "build" / "generated-from").is_file() and (root / "Makefile").is_file() else None


def own_build() -> Path | None:
    """The build tree of the package's own library in a checkout (its HIL node in bin/, the
    cross build in aarch64/), whatever the current folder; None for a wheel."""
    checkout = own_checkout()
    return checkout / "build" if checkout is not None else None


def fix_command(path: str) -> str:
    """The commands that put the variants of the config at `path`, as it is now, into the library in
    use, for one-line errors: what follows "run `" (its closing backquote included)."""
    build = build_dir()
    if build is not None:  # quadnmpc build: make build GENERATED= QN_BUILD= of a checkout or a wheel's sources
        gen = generated_dir() or "DIR"
        return f"quadnmpc codegen --config {path} --out {gen}` and `quadnmpc build --generated {gen} --out {build}`"
    own = own_build()
    if own is not None:
        gen = Path((own / "generated-from").read_text().strip())
        return f"quadnmpc codegen --config {path} --out {gen}` and `make -C {own.parent} build`"
    return (f"quadnmpc codegen --config {path} --out DIR` and `quadnmpc build --generated DIR --out BUILD`, "
            f"then fly it with {BUILD_ENV}=BUILD (docs/your_airframe.md)")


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
