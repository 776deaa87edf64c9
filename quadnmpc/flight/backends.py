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


def backend_note(cfg: Config, backend: str) -> str | None:
    """The one line a command prints when the backend cannot run the config's KKT solver: CasADi's
    Ipopt has MUMPS only, so the casadi backend runs MUMPS whatever [solver] linear_solver says (the
    solution is the same; the C backend's LDL and MUMPS agree to 1e-9, tests/test_linear_solver.py)."""
    if backend == "casadi" and cfg.solver.linear_solver != "mumps":
        return (f"the casadi backend runs MUMPS, CasADi's only KKT solver "
                f"([solver] linear_solver = \"{cfg.solver.linear_solver}\" is the c backend's)")
    return None


def ipopt_version(ctl: Controller) -> str:
    """The Ipopt the backend runs: Debian's, linked into the C library, or CasADi's bundled one."""
    version = getattr(ctl, "ipopt_version", None)
    if version:
        return str(version)
    import casadi
    return f"bundled with casadi {casadi.__version__}"
