"""Which built C library the Python side flies: the package's own (its cffi extension beside this
file: `make build` in the checkout, or a wheel), or a library of one's own, `make build
GENERATED=DIR QN_BUILD=BUILD`, named by QUADNMPC_BUILD=BUILD (its extension in BUILD/python/, its
HIL node in BUILD/bin/). One place, read by the C backend, the HIL node and the up-front checks."""
from __future__ import annotations

import importlib.machinery
import importlib.util
import json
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


def generated_entry(generated: Path, path: str | None, variant: str) -> dict | None:
    """The manifest entry of `generated` for the config at `path` (for `variant` when no path is
    known), or None when that folder was not generated from it."""
    try:
        entries = json.loads((generated / "manifest.json").read_text())["variants"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    if path is None:
        return next((e for e in entries if e.get("name") == variant), None)
    mine = [e for e in entries if (generated / e.get("config_path", "")).resolve() == Path(path).resolve()]
    return next((e for e in mine if e.get("name") == variant), mine[0] if mine else None)


def below_horizon(entry: dict) -> bool:
    """The manifest says the variant was generated with --allow-unstable: its horizon is below the
    stabilizing horizon of its certificate, or there is none."""
    sh = entry.get("stabilizing_horizon")
    return sh is None or entry.get("horizon", 0) < sh


def fix_command(path: str | None, variant: str) -> str:
    """The commands that put the variants of the config at `path` (None: unknown), as it is now,
    into the library in use, for one-line errors: what follows "run `" (its closing backquote
    included). They regenerate into the library's generated folder only when that folder was
    generated from this config (a user's copy of paper.toml must not overwrite the checkout's
    paper_* variants), with --allow-unstable when the manifest says the variant needed it."""
    build, own = build_dir(), own_build()
    if build is not None:  # quadnmpc build: make build GENERATED= QN_BUILD= of a checkout or a wheel's sources
        gen, then = generated_dir(), f"quadnmpc build --generated {generated_dir()} --out {build}"
    elif own is not None:
        gen, then = Path((own / "generated-from").read_text().strip()), f"make -C {own.parent} build"
    else:
        gen = then = None
    entry = generated_entry(gen, path, variant) if gen is not None else None
    if entry is None:
        return (f"quadnmpc codegen --config {path or '<its config>'} --out DIR` and `quadnmpc build --generated "
                f"DIR --out BUILD` (DIR and BUILD folders of your own), then fly it with {BUILD_ENV}=BUILD "
                f"(docs/your_airframe.md)")
    config = path or (gen / entry["config_path"]).resolve()
    unstable = " --allow-unstable" if below_horizon(entry) else ""
    return f"quadnmpc codegen --config {config} --out {gen}{unstable}` and `{then}`"


def build_command() -> str:
    """The command that builds the library in use, for one-line errors: `quadnmpc build` into
    $QUADNMPC_BUILD, else the checkout's `make build`."""
    build = build_dir()
    return f"quadnmpc build --generated DIR --out {build}" if build is not None else "make build"


def load_extension() -> ModuleType:
    """The cffi extension of the library in use; ImportError when it is not built (the message
    names what is missing, not the fix: build_command)."""
    build = build_dir()
    if build is None:
        from . import _ffi  # type: ignore[attr-defined]
        return _ffi
    folder = build / "python"
    found = [folder / f"_ffi{s}" for s in importlib.machinery.EXTENSION_SUFFIXES if (folder / f"_ffi{s}").exists()]
    if not found:
        raise ImportError(f"no _ffi extension in {folder} ({BUILD_ENV}={build})")
    spec = importlib.util.spec_from_file_location(f"{__package__}._ffi", found[0])
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
