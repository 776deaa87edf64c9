"""The C backend: the same libquadnmpc that flies, through cffi (pybind/_ffi, built by `make build`).

A thin face of c_runtime/: numpy in, codegen.solution.Solution out. Every decision (warm start,
statuses, fallback) is the C library's; nothing here re-implements it. Solves release the GIL
(cffi API mode calls C functions with the GIL released).
"""
from __future__ import annotations

import dataclasses
import threading
from pathlib import Path
from dataclasses import dataclass

import numpy as np

from ..codegen import certificate
from ..codegen.checks import boolean
from ..codegen.config import LINEAR_SOLVERS, NU, NX, SOLVER_OPTIONS, Config, solver_option_error
from ..codegen.solution import KKT_ORDERINGS, Solution
from .library import build_command, build_dir, fix_command, load_extension


class CLibraryError(RuntimeError):
    """The C library is not built, lacks the variant, or was generated from another config."""


class CSolverError(RuntimeError):
    """The C library returned an error status that is not a control decision (e.g. bad options)."""


class WeightsRefused(CSolverError):
    """qn_set_weights would refuse the weights; the message is qn_check_weights's line."""


def _load():
    try:
        _ffi = load_extension()
    except ImportError as e:
        raise CLibraryError(f"the C library's Python extension is not built ({e}): run `{build_command()}`") from None
    return _ffi.ffi, _ffi.lib


def available_variants() -> list[str]:
    """The variants compiled into the library (qn_problem_<variant> symbols)."""
    _, lib = _load()
    return sorted(n[len("qn_problem_"):] for n in dir(lib) if n.startswith("qn_problem_"))


def variant_digests() -> dict[str, str]:
    """Every variant of the library with the config digest it was generated from."""
    ffi, lib = _load()
    return {v: ffi.string(ffi.addressof(lib, f"qn_problem_{v}").config_digest).decode() for v in available_variants()}


def library_miss(variant: str, cfg: Config | None, digests: dict[str, str]) -> str | None:
    """Why `variant` (of cfg, when given) cannot fly from the library whose variants and digests
    are `digests`: one line naming the variant, the config and the command that fixes it; None
    when it can. The up-front checks (flight/preflight.py) and CController word it alike."""
    build = build_dir()
    where = f"the C library in {build}" if build else "the C library"
    path = (cfg.path or cfg.source) if cfg else None
    fix = fix_command(str(Path(path).resolve()) if path else None, variant)
    if variant not in digests:
        has = "" if path else f" (it has: {', '.join(sorted(digests)) or 'none'})"
        return f"variant {variant}{f' of {path}' if path else ''} is not in {where}{has}: run `{fix}"
    if cfg is not None and digests[variant] != cfg.digest:
        return (f"variant {variant} in {where} was generated from another version of {path} "
                f"(config digest differs): run `{fix}")
    return None


@dataclass(frozen=True)
class Options:
    """qn_options, with the linear solver by name ("ldl" or "mumps", codegen.config.LINEAR_SOLVERS)."""
    tol: float
    max_iter: int
    max_cpu_time: float
    deadline_s: float
    print_level: int
    linear_solver: str
    decrease_alpha: float  # the bar of qn_stats.decrease_ok
    disturbance_observer: bool  # qn_options.disturbance_observer (docs/observer.md)


OPTION_FIELDS = tuple(Options.__dataclass_fields__)


def _from_c(o) -> Options:
    solver = LINEAR_SOLVERS[o.linear_solver] if 0 <= o.linear_solver < len(LINEAR_SOLVERS) else str(o.linear_solver)
    return Options(tol=float(o.tol), max_iter=int(o.max_iter), max_cpu_time=float(o.max_cpu_time),
                   deadline_s=float(o.deadline_s), print_level=int(o.print_level), linear_solver=solver,
                   decrease_alpha=float(o.decrease_alpha), disturbance_observer=bool(o.disturbance_observer))


def _to_c(ffi, opts: Options):
    """qn_options, checked first with the config's ranges (config.SOLVER_OPTIONS, the runtime's)."""
    for k in OPTION_FIELDS:
        msg = solver_option_error(k, getattr(opts, k)) if k in SOLVER_OPTIONS else boolean(getattr(opts, k))
        if msg is not None:
            raise CSolverError(f"bad_options: {k} {msg}")
    o = ffi.new("qn_options *")
    o.tol, o.max_iter, o.max_cpu_time = float(opts.tol), int(opts.max_iter), float(opts.max_cpu_time)
    o.deadline_s = float(opts.deadline_s)
    o.print_level, o.linear_solver = int(opts.print_level), LINEAR_SOLVERS.index(opts.linear_solver)
    o.decrease_alpha = float(opts.decrease_alpha)
    o.disturbance_observer = 1 if opts.disturbance_observer else 0
    return o


_NAMES: dict[tuple[object, int], str] = {}  # (the C function, code) -> its name, read once


def _c_name(ffi, name_of, code: int) -> str:
    """The constant string a qn_*_string function gives for a code, decoded once per code."""
    key = (name_of, code)
    if key not in _NAMES:
        _NAMES[key] = ffi.string(name_of(code)).decode()
    return _NAMES[key]


class CController:
    """mu_N by the generated C controller (Ipopt linked into libquadnmpc)."""

    backend = "c"

    def __init__(self, cfg_or_variant: Config | str, controller: str | None = None, *,
                 tol: float | None = None, max_iter: int | None = None,
                 max_cpu_time: float | None = None, deadline_s: float | None = None,
                 print_level: int | None = None, linear_solver: str | None = None,
                 decrease_alpha: float | None = None, disturbance_observer: bool | None = None):
        ffi, lib = _load()
        self._ffi, self._lib = ffi, lib
        if isinstance(cfg_or_variant, Config):
            self.cfg: Config | None = cfg_or_variant
            self.controller = controller or cfg_or_variant.controller
            self.variant = cfg_or_variant.variant(self.controller)
        else:
            self.cfg = None
            self.variant = str(cfg_or_variant)
        symbol = f"qn_problem_{self.variant}"
        if not hasattr(lib, symbol) and (miss := library_miss(self.variant, self.cfg, variant_digests())):
            raise CLibraryError(miss)
        # read-only: the descriptor lives in the library's read-only data
        self._problem = ffi.addressof(lib, symbol)
        self.digest = ffi.string(self._problem.config_digest).decode()
        built_for = ffi.string(self._problem.controller_name).decode()
        if self.cfg is None:
            self.controller = controller or built_for
        if self.controller != built_for:
            raise CLibraryError(f"variant {self.variant} is the {built_for} controller, not {self.controller}")
        if self.cfg is not None:
            if miss := library_miss(self.variant, self.cfg, {self.variant: self.digest}):
                raise CLibraryError(miss)
            s = self.cfg.solver
            defaults = Options(**{k: getattr(s, k) for k in OPTION_FIELDS if k in SOLVER_OPTIONS and k != "decrease_alpha"},
                               decrease_alpha=certificate.decrease_alpha(self.cfg),
                               disturbance_observer=self.cfg.observer.enabled)
        else:
            defaults = _from_c(self._problem.default_options)
        given = dict(tol=tol, max_iter=max_iter, max_cpu_time=max_cpu_time, deadline_s=deadline_s,
                     print_level=print_level, linear_solver=linear_solver, decrease_alpha=decrease_alpha,
                     disturbance_observer=disturbance_observer)
        opts = dataclasses.replace(defaults, **{k: v for k, v in given.items() if v is not None})
        self._options = _to_c(ffi, opts)
        out = ffi.new("qn_solver **")
        # the runtime serializes every call into Ipopt (its own lock); the GIL is released meanwhile
        rc = lib.qn_create_status(self._problem, self._options, out)
        if rc != lib.QN_OK:
            raise CSolverError(f"qn_create({self.variant}): {self._status(rc)}"
                               + (f" (options {opts})" if rc == lib.QN_ERR_OPTIONS else ""))
        self._solver = ffi.gc(out[0], lib.qn_free)
        self.horizon = int(lib.qn_horizon(self._solver))
        self.delta = float(self._problem.delta)
        self.alpha_N = float(self._problem.alpha_N)
        self.ipopt_version = ffi.string(lib.qn_ipopt_version()).decode()
        self._stats = ffi.new("qn_stats *")
        self._u = np.zeros(NU)
        self._states = np.zeros((self.horizon + 1, NX))
        self._inputs = np.zeros((self.horizon, NU))
        # the output buffers' C views, made once: a solve then converts only x0 and x_ref
        self._u_c, self._states_c, self._inputs_c = (ffi.from_buffer("double[]", a)
                                                     for a in (self._u, self._states, self._inputs))
        self._lock = threading.Lock()  # this controller's buffers, when threads share it

    def _status(self, rc: int) -> str:
        return _c_name(self._ffi, self._lib.qn_status_string, rc)

    @property
    def options(self) -> Options:
        """The options in effect (the config's [solver] table and the overrides)."""
        return _from_c(self._options)

    @property
    def linear_solver(self) -> str:
        """The KKT solver this controller runs ("ldl", "mumps" or "block"; fixed at creation)."""
        return self.options.linear_solver

    def set_options(self, *, tol: float | None = None, max_iter: int | None = None,
                    max_cpu_time: float | None = None, deadline_s: float | None = None,
                    print_level: int | None = None, decrease_alpha: float | None = None,
                    disturbance_observer: bool | None = None) -> None:
        """Change options between solves (qn_set_options); a bad value raises and changes nothing.
        The linear solver is fixed at creation."""
        given = dict(tol=tol, max_iter=max_iter, max_cpu_time=max_cpu_time, deadline_s=deadline_s,
                     print_level=print_level, decrease_alpha=decrease_alpha, disturbance_observer=disturbance_observer)
        new = _to_c(self._ffi, dataclasses.replace(self.options, **{k: v for k, v in given.items() if v is not None}))
        with self._lock:
            rc = self._lib.qn_set_options(self._solver, new)
        if rc != self._lib.QN_OK:
            raise CSolverError(f"qn_set_options({self.variant}): {self._status(rc)}")
        self._options = new

    @property
    def weights(self) -> tuple[np.ndarray, np.ndarray]:
        """diag Q and diag R in effect (qn_get_weights)."""
        q, r = np.empty(NX), np.empty(NU)
        self._lib.qn_get_weights(self._solver, self._ffi.from_buffer("double[]", q), self._ffi.from_buffer("double[]", r))
        return q, r

    def set_weights(self, q: np.ndarray | list[float], r: np.ndarray | list[float]) -> None:
        """Retune Q = diag(q), R = diag(r) between solves (qn_set_weights): refused as a whole, with
        the weights in effect kept, unless finite and > 0 and, for the proposed controller, within
        the weight condition (16)."""
        q = np.ascontiguousarray(q, dtype=float)
        r = np.ascontiguousarray(r, dtype=float)
        if q.shape != (NX,) or r.shape != (NU,):
            raise ValueError(f"q must have shape ({NX},) and r ({NU},), got {q.shape} and {r.shape}")
        ffi, lib = self._ffi, self._lib
        message = ffi.new("char[]", lib.QN_MESSAGE_SIZE)
        if lib.qn_check_weights(self._problem, ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", r),
                                message) != lib.QN_OK:
            raise WeightsRefused(f"qn_set_weights({self.variant}): {ffi.string(message).decode()}")
        with self._lock:
            rc = lib.qn_set_weights(self._solver, ffi.from_buffer("double[]", q), ffi.from_buffer("double[]", r))
        if rc != lib.QN_OK:
            raise CSolverError(f"qn_set_weights({self.variant}): {self._status(rc)}")

    @property
    def input_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The input bounds in effect, (lo, hi) of (T, roll command, pitch command) in N/kg and rad
        (qn_get_input_bounds)."""
        lo, hi = np.empty(NU), np.empty(NU)
        self._lib.qn_get_input_bounds(self._solver, self._ffi.from_buffer("double[]", lo),
                                      self._ffi.from_buffer("double[]", hi))
        return lo, hi

    def set_input_bounds(self, lo: np.ndarray | list[float], hi: np.ndarray | list[float]) -> None:
        """Narrow the input bounds for the next solves (qn_set_input_bounds): refused as a whole, the
        bounds in effect kept, unless finite, within the generated bounds and with the hover input
        strictly inside."""
        lo = np.ascontiguousarray(lo, dtype=float)
        hi = np.ascontiguousarray(hi, dtype=float)
        if lo.shape != (NU,) or hi.shape != (NU,):
            raise ValueError(f"lo and hi must have shape ({NU},), got {lo.shape} and {hi.shape}")
        with self._lock:
            rc = self._lib.qn_set_input_bounds(self._solver, self._ffi.from_buffer("double[]", lo),
                                               self._ffi.from_buffer("double[]", hi))
        if rc != self._lib.QN_OK:
            g_lo, g_hi = (np.asarray(b).round(4).tolist() for b in self.input_bounds)
            raise CSolverError(f"qn_set_input_bounds({self.variant}): {self._status(rc)}: lo {lo.tolist()}, "
                               f"hi {hi.tolist()} must be finite, within the generated bounds "
                               f"({g_lo}, {g_hi} in effect) and hold the hover input strictly inside")

    @property
    def terminal_weight(self) -> np.ndarray:
        """T in effect (qn_get_terminal_weight); zero for the proposed controller."""
        T = np.empty((NX, NX))
        self._lib.qn_get_terminal_weight(self._solver, self._ffi.from_buffer("double[]", T))
        return T

    def dynamics(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """x+ = f_delta(x, u), the generated Euler model (11) (qn_eval_dynamics)."""
        ffi = self._ffi
        x = np.ascontiguousarray(x, dtype=float)
        u = np.ascontiguousarray(u, dtype=float)
        if x.shape != (NX,) or u.shape != (NU,):
            raise ValueError(f"x must have shape ({NX},) and u ({NU},), got {x.shape} and {u.shape}")
        out = np.empty(NX)
        rc = self._lib.qn_eval_dynamics(self._problem, ffi.from_buffer("double[]", x), ffi.from_buffer("double[]", u),
                                        ffi.from_buffer("double[]", out))
        if rc != self._lib.QN_OK:
            raise ValueError(f"qn_eval_dynamics: {self._status(rc)}")
        return out

    def set_disturbance(self, d: np.ndarray | list[float]) -> None:
        """The disturbance estimate d (3, m/s^2, world frame) the next solves predict with
        (qn_set_disturbance): bounded so that its equilibrium lies inside the input bounds; with the
        observer on, the filter continues from it. NaN or Inf raises ValueError and changes nothing."""
        d = np.ascontiguousarray(d, dtype=float)
        if d.shape != (3,):
            raise ValueError(f"d must have shape (3,), got {d.shape}")
        with self._lock:
            rc = self._lib.qn_set_disturbance(self._solver, self._ffi.from_buffer("double[]", d))
        if rc == self._lib.QN_ERR_BAD_INPUT:
            raise ValueError(f"qn_set_disturbance({self.variant}): d must be finite (got {d.tolist()})")
        if rc != self._lib.QN_OK:
            raise CSolverError(f"qn_set_disturbance({self.variant}): {self._status(rc)}")

    def reset(self) -> None:
        """Forget the previous plan and the disturbance estimate: the next solve starts cold."""
        with self._lock:
            self._lib.qn_reset_warm_start(self._solver)

    def solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution:
        """mu_N(x0) towards x_ref: one reference (8,) or one per node (N+1, 8)."""
        x0 = np.ascontiguousarray(x0, dtype=float)
        x_ref = np.ascontiguousarray(x_ref, dtype=float)
        if x0.shape != (NX,):
            raise ValueError(f"x0 must have shape ({NX},), got {x0.shape}")
        with self._lock:
            return self._solve(x0, x_ref)

    def _solve(self, x0: np.ndarray, x_ref: np.ndarray) -> Solution:
        ffi, lib = self._ffi, self._lib
        st = self._stats
        x0_c, x_ref_c = ffi.from_buffer("double[]", x0), ffi.from_buffer("double[]", x_ref)
        if x_ref.shape == (NX,):
            rc = lib.qn_solve(self._solver, x0_c, x_ref_c, self._u_c, st)
        elif x_ref.shape == (self.horizon + 1, NX):
            rc = lib.qn_solve_tracking(self._solver, x0_c, x_ref_c, self.horizon + 1, self._u_c, st)
        else:
            raise ValueError(f"x_ref must have shape ({NX},) or ({self.horizon + 1}, {NX}), got {x_ref.shape}")
        status = self._status(rc)
        if not lib.qn_status_has_input(rc):
            raise CSolverError(f"qn_solve({self.variant}): {status}: {ffi.string(st.message).decode()}")
        lib.qn_get_predicted_states(self._solver, self._states_c, self.horizon + 1)
        lib.qn_get_predicted_inputs(self._solver, self._inputs_c, self.horizon)
        return Solution(u=self._u.copy(), status=status, iterations=st.iterations, solve_time_s=st.solve_time_s,
                        value_function=st.cost, states=self._states.copy(), inputs=self._inputs.copy(),
                        ipopt_status=_c_name(ffi, lib.qn_ipopt_status_string, st.ipopt_status),
                        consecutive_fallbacks=st.consecutive_fallbacks, decrease_ratio=st.decrease_ratio,
                        disturbance=np.array(ffi.unpack(st.disturbance, 3)),
                        primal_infeasibility=st.primal_infeasibility,
                        dual_infeasibility=st.dual_infeasibility,
                        kkt_ordering=KKT_ORDERINGS[st.kkt_ordering] if 0 <= st.kkt_ordering < len(KKT_ORDERINGS)
                        else str(st.kkt_ordering),
                        inertia_corrections=st.inertia_corrections, lock_wait_s=st.lock_wait_s,
                        attitude_bias=np.array(ffi.unpack(st.attitude_bias, 2)))
