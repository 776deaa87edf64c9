"""Before anything flies: every variant a command needs is in the C library and was generated from
its config as it is now (the digest). A miss is one line naming the variant, the config file and
the command that fixes it (VariantError: the CLI prints it and exits 2)."""
from __future__ import annotations

from pathlib import Path
from typing import Iterable

from ..codegen.config import Config


class VariantError(ValueError):
    """A variant the flight needs is missing from the C library or stale; the message is one line."""


def fix_command(cfg: Config) -> str:
    """The commands that put cfg's variants, as the config is now, into the library in use."""
    from ..pybind.library import build_dir, generated_dir
    path = Path(cfg.path or cfg.source).resolve()
    build = build_dir()
    if build is None:
        return f"quadnmpc codegen --config {path}` and `make build` (in the quadnmpc checkout)"
    gen = generated_dir() or "DIR"
    # quadnmpc build: make build GENERATED= QN_BUILD= of a checkout, or of the sources a wheel carries
    return f"quadnmpc codegen --config {path} --out {gen}` and `quadnmpc build --generated {gen} --out {build}`"


def check_variants(needs: Iterable[tuple[Config, str]]) -> None:
    """Every (config, controller) of `needs` is a variant of the C library in use with the config's
    digest; else VariantError for the first that is not."""
    from ..pybind.controller import CLibraryError, variant_digests
    from ..pybind.library import build_dir
    try:
        built = variant_digests()
    except CLibraryError as e:
        raise VariantError(str(e)) from None
    where = f"the C library in {build_dir()}" if build_dir() else "the C library"
    for cfg, controller in needs:
        name, path = cfg.variant(controller), cfg.path or cfg.source
        if name not in built:
            raise VariantError(f"variant {name} of {path} is not in {where}: run `{fix_command(cfg)}")
        if built[name] != cfg.digest:
            raise VariantError(f"variant {name} in {where} was generated from another version of {path} "
                               f"(config digest differs): run `{fix_command(cfg)}")
