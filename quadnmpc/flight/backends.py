"""Controller backends behind one interface (closed_loop.Controller): a backend is a choice."""
from __future__ import annotations

from ..codegen.certificate import decrease_alpha
from ..codegen.config import NX, Config
from .closed_loop import Controller

BACKENDS = ("c", "casadi")
# Run-time weights q1..q8, r1..r3 (`--weights`), flown with qn_set_weights; None: the config's.
Weights = tuple[float, ...] | None


def retuned(cfg: Config, weights: Weights) -> Config:
    """The config as flown with run-time weights: what the closed loop (l, (9)) and the casadi
    backend use; the C library keeps the generated variant and sets the weights."""
    return cfg if weights is None else cfg.replace(Q=tuple(weights[:NX]), R=tuple(weights[NX:]))


def make_controller(cfg: Config, controller: str, backend: str, weights: Weights = None) -> Controller:
    """`c`: the generated C library through cffi (the binary that flies); `casadi`: the reference."""
    if backend == "casadi":
        from ..codegen.reference import CasadiController
        return CasadiController(retuned(cfg, weights), controller)
    if backend == "c":
        from ..pybind.controller import CController
        c = CController(cfg, controller)
        if weights is not None:
            c.set_weights(weights[:NX], weights[NX:])
            c.set_options(decrease_alpha=decrease_alpha(retuned(cfg, weights)))
        return c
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
