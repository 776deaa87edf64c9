"""Step 4 of the emitter (emit.py): the problem descriptor qn_problem_<variant>.{c,h}, data only
(dims, bounds, u_init, weights and model constants, options, certificate, digest) and pointers to
the variant's generated function set, written as C99 that reads back exactly (doubles by repr)."""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .certificate import certified_stable, decrease_alpha, enforced, verdicts, weight_limit_gains
from .config import NU, NX, Config
from .observer import OBSERVER_NOISE
from .ocp import IPOPT_OPTIONS, MODEL_CONSTANTS, N_THETA, START_OPTIONS, Layout, Ocp, hover_linearisation

# Bumped when the layout of struct qn_problem or of the public structs changes; quadnmpc.h's
# QN_ABI_VERSION must agree.
ABI_VERSION = 6
# The functions of a transcription (ocp.Transcription.functions): those Ipopt evaluates, the Euler
# model (plants, examples, the cold start), the stage cost (the runtime's decrease ratio) and the
# disturbance observer's filter step and bound (codegen/observer.py, the runtime's observer.c).
FUNCTIONS = ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_hess_l", "dyn_disc", "stage_cost",
             "observer_step", "disturbance_bound")
# Every generated symbol starts with it, so a firmware's own CasADi code cannot clash with ours.
SYMBOL_PREFIX = "qn_gen_"
CONTROLLER_ENUM = {"proposed": "QN_CONTROLLER_PROPOSED", "terminal": "QN_CONTROLLER_TERMINAL"}


class CodegenError(ValueError):
    """Code generation refused or failed; the message is one line."""


@dataclass(frozen=True)
class Variant:
    cfg: Config
    controller: str

    @property
    def name(self) -> str:
        return self.cfg.variant(self.controller)


@dataclass(frozen=True)
class FunctionSet:
    """The generated functions of a (controller, N): every setting with both shares them."""
    controller: str
    horizon: int

    @property
    def name(self) -> str:
        return f"{SYMBOL_PREFIX}{self.controller}_n{self.horizon}"

    def symbol(self, fname: str) -> str:
        return f"{self.name}_{fname}"


def function_set(v: Variant) -> FunctionSet:
    return FunctionSet(v.controller, v.cfg.horizon)


def c_double(x: float) -> str:
    """A C literal that reads back as exactly this double (repr is the shortest round trip)."""
    x = float(x)
    if math.isinf(x):
        return "INFINITY" if x > 0 else "-INFINITY"
    if math.isnan(x):
        raise CodegenError("NaN in problem data")
    s = repr(x)
    return s if any(c in s for c in ".eE") else s + ".0"


def c_array(name: str, values: np.ndarray, per_line: int = 6) -> str:
    vals = [c_double(x) for x in np.asarray(values, float).ravel()]
    lines = [", ".join(vals[i:i + per_line]) for i in range(0, len(vals), per_line)]
    body = ",\n  ".join(lines)
    return f"static const double {name}[{len(vals)}] = {{\n  {body}\n}};\n"


def c_string(s: str) -> str:
    if any(c in s for c in '"\\\n') or not s.isprintable():
        raise CodegenError(f"cannot write {s!r} as a C string")
    return f'"{s}"'


def ipopt_option_rows(options: dict[str, float | int | str]) -> list[str]:
    rows = []
    for key in sorted(options):
        val = options[key]
        if isinstance(val, bool):
            raise CodegenError(f"Ipopt option {key}: booleans are written as 'yes'/'no' strings")
        if isinstance(val, str):
            rows.append(f"  {{{c_string(key)}, QN_IPOPT_STR, {c_string(val)}, 0, 0.0}},")
        elif isinstance(val, int):
            rows.append(f"  {{{c_string(key)}, QN_IPOPT_INT, NULL, {val}, 0.0}},")
        else:
            rows.append(f"  {{{c_string(key)}, QN_IPOPT_NUM, NULL, 0, {c_double(val)}}},")
    return rows


def option_table(name: str, options: dict[str, float | int | str]) -> list[str]:
    rows = ipopt_option_rows(options)
    return [f"static const qn_ipopt_option {name}[{max(len(rows), 1)}] = {{",
            *(rows or ['  {"", QN_IPOPT_STR, NULL, 0, 0.0},']), "};", ""]


def certificate_entry(v: dict) -> str:
    """One verdict of certificate.verdicts as a qn_certificate initialiser."""
    if "error" in v:
        return f"{{{c_string(v['method'])}, 0, 0.0, 0, 0}}"
    sh = v["stabilizing_horizon"]
    return (f"{{{c_string(v['method'])}, 1, {c_double(v['alpha_N'])}, {sh if sh is not None else 0}, "
            f"{1 if v['stable'] and not v['refuted'] else 0}}}")


def function_entry(fs: FunctionSet, fname: str) -> str:
    sym = fs.symbol(fname)
    return (f"{{{c_string(fname)}, {sym}, {sym}_work, {sym}_n_in, {sym}_n_out, "
            f"{sym}_sparsity_in, {sym}_sparsity_out}}")


def layout_fields(lay: Layout) -> dict[str, int]:
    """qn_layout of quadnmpc_problem.h, from ocp.Layout: the one description of the stages."""
    return {"stage": lay.stage, "x_offset": lay.x(0).start, "u_offset": lay.u(0).start, "g_block": lay.g_block,
            "p_x0": lay.p_x0, "p_ref": lay.p_ref, "p_theta": lay.theta.start}


def descriptor_source(v: Variant, o: Ocp) -> str:
    cfg, lay, cert, fs = v.cfg, o.layout, enforced(v.cfg), function_set(v)
    s = cfg.solver
    A, B = hover_linearisation(cfg)
    sh = cert.stabilizing_horizon
    tables = {"ipopt_options": IPOPT_OPTIONS, **{f"{k}_ipopt_options": v for k, v in START_OPTIONS.items()}}
    if START_OPTIONS["cold"].keys() != START_OPTIONS["warm"].keys():
        raise CodegenError("START_OPTIONS: cold and warm starts must set the same Ipopt options")
    fields = [
        f"  .abi_version = {ABI_VERSION},",
        f"  .name = {c_string(v.name)},",
        f"  .controller = {CONTROLLER_ENUM[v.controller]},",
        f"  .controller_name = {c_string(v.controller)},",
        f"  .config_digest = {c_string(cfg.digest)},",
        f"  .horizon = {lay.horizon},",
        f"  .delta = {c_double(cfg.delta)},",
        f"  .nx = {NX},",
        f"  .nu = {NU},",
        f"  .n_w = {lay.n_w},",
        f"  .n_g = {lay.n_g},",
        f"  .n_p = {lay.n_p},",
        f"  .n_theta = {N_THETA},",
        "  .lbw = lbw,",
        "  .ubw = ubw,",
        "  .lbg = lbg,",
        "  .ubg = ubg,",
        "  .u_init = u_init,",
        "  .cold_start_gain = cold_start_gain,",
        "  .theta = theta,",
        "  .hover_a = hover_a,",
        "  .hover_b = hover_b,",
        "  .weight_limit_gain = weight_limit_gain,",
        "  .observer_noise = observer_noise,",
        f"  .default_options = {{.tol = {c_double(s.tol)}, .max_iter = {s.max_iter}, "
        f".max_cpu_time = {c_double(s.max_cpu_time)}, .deadline_s = {c_double(s.deadline_s)}, "
        f".print_level = {s.print_level}, "
        f".linear_solver = QN_LINEAR_SOLVER_{s.linear_solver.upper()}, "
        f".decrease_alpha = {c_double(decrease_alpha(cfg))}, "
        f".disturbance_observer = {1 if cfg.observer.enabled else 0}}},",
        *(line for name, table in tables.items()
          for line in (f"  .{name} = {name},", f"  .n_{name} = {len(table)},")),
        f"  .alpha_N = {c_double(cert.alpha_N)},",
        f"  .stabilizing_horizon = {sh if sh is not None else 0},",
        f"  .certified_stable = {1 if certified_stable(cfg) else 0},",
        f"  .certificate_method = {c_string(cert.method)},",
        f"  .certificates = {{{', '.join(certificate_entry(x) for x in verdicts(cfg).values())}}},",
    ]
    fields += [f"  .{k} = {function_entry(fs, k)}," for k in FUNCTIONS]
    fields.append(f"  .layout = {{{', '.join(f'.{k} = {n}' for k, n in layout_fields(lay).items())}}},")
    return "\n".join([
        f"/* Problem descriptor of {v.name}: data only, generated by codegen/emit.py from {Path(cfg.source).name}.",
        " * Do not edit: run `make codegen`. */",
        "#include <math.h>",
        "#include <stddef.h>",
        "",
        '#include "quadnmpc_problem.h"',
        f'#include "qn_problem_{v.name}.h"',
        f'#include "{fs.name}.h"',
        "",
        c_array("lbw", o.lbw), c_array("ubw", o.ubw), c_array("lbg", o.lbg), c_array("ubg", o.ubg),
        c_array("u_init", o.u_init),
        "/* K of the cold start's rollout u = u_init - K (x - x_ref): the LQR gain of (11) at hover, row-major */",
        c_array("cold_start_gain", o.cold_start_gain.ravel()),
        "/* theta, the parameters at the end of p that a solver may change (codegen/ocp.py THETA_BLOCKS):",
        " * q (8), r (3), T (64, row-major; zero for the proposed controller), the model's",
        f" * {', '.join(MODEL_CONSTANTS)}, then the disturbance d (3, zero) */",
        c_array("theta", o.theta),
        "/* (11) linearised at hover, row-major: qn_set_weights solves its Riccati equation anew */",
        c_array("hover_a", A.ravel()), c_array("hover_b", B.ravel()),
        "/* the weight condition (16): r_i <= gain_i q_(6,7,8 for i = 1,2,3) */",
        c_array("weight_limit_gain", np.array(weight_limit_gains(cfg, cfg.certificate.sigma))),
        f"/* the disturbance observer's noise ([observer]): {', '.join(OBSERVER_NOISE)} */",
        c_array("observer_noise", np.array(cfg.observer.noise())),
        "/* Ipopt's settings shared with the casadi backend (codegen/ocp.py IPOPT_OPTIONS, START_OPTIONS):",
        " * on every solve, then those of a cold or of a warm start. */",
        *(line for name, table in tables.items() for line in option_table(name, table)),
        f"const qn_problem qn_problem_{v.name} = {{",
        *fields,
        "};",
        "",
    ])


def descriptor_header(v: Variant, o: Ocp) -> str:
    guard = f"QN_PROBLEM_{v.name.upper()}_H"
    up = v.name.upper()
    return "\n".join([
        f"/* Problem descriptor of {v.name}, generated by codegen/emit.py. Do not edit: run `make codegen`. */",
        f"#ifndef {guard}",
        f"#define {guard}",
        "",
        '#include "quadnmpc.h"',
        "",
        "#ifdef __cplusplus",
        'extern "C" {',
        "#endif",
        "",
        f"#define QN_{up}_HORIZON {o.layout.horizon}",
        f"#define QN_{up}_N_W {o.layout.n_w}",
        "",
        f"QN_EXPORT extern const qn_problem qn_problem_{v.name};",
        "",
        "#ifdef __cplusplus",
        "}",
        "#endif",
        "",
        f"#endif /* {guard} */",
        "",
    ])


def write_descriptor(v: Variant, o: Ocp, out: Path) -> list[Path]:
    c, h = out / f"qn_problem_{v.name}.c", out / f"qn_problem_{v.name}.h"
    c.write_text(descriptor_source(v, o))
    h.write_text(descriptor_header(v, o))
    return [c, h]
