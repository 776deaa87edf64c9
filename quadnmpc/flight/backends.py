"""Controller backends behind one interface (closed_loop.Controller): a backend is a choice."""
from __future__ import annotations

from ..codegen.config import Config
from .closed_loop import Controller

BACKENDS = ("c", "casadi")


def make_controller(cfg: Config, controller: str, backend: str) -> Controller:
    """`c`: the generated C library through cffi (the binary that flies); `casadi`: the reference."""
    if backend == "casadi":
        from ..codegen.reference import CasadiController
        return CasadiController(cfg, controller)
    if backend == "c":
        from ..pybind.controller import CController
        return CController(cfg, controller)
    raise ValueError(f"unknown backend {backend!r}")


def ipopt_version(ctl: Controller) -> str:
    """The Ipopt the backend runs: Debian's, linked into the C library, or CasADi's bundled one."""
    version = getattr(ctl, "ipopt_version", None)
    if version:
        return str(version)
    import casadi
    return f"bundled with casadi {casadi.__version__}"
