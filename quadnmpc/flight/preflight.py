"""Before anything flies: every variant a command needs is in the C library and was generated from
its config as it is now (the digest). A miss is one line naming the variant, the config file and
the command that fixes it (VariantError: the CLI prints it and exits 2)."""
from __future__ import annotations

from typing import Iterable

from ..codegen.config import Config


class VariantError(ValueError):
    """A variant the flight needs is missing from the C library or stale; the message is one line."""


def check_variants(needs: Iterable[tuple[Config, str]]) -> None:
    """Every (config, controller) of `needs` is a variant of the C library in use with the config's
    digest; else VariantError for the first that is not."""
    from ..pybind.controller import CLibraryError, library_miss, variant_digests
    try:
        built = variant_digests()
    except CLibraryError as e:
        raise VariantError(str(e)) from None
    for cfg, controller in needs:
        if miss := library_miss(cfg.variant(controller), cfg, built):
            raise VariantError(miss)
