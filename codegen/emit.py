"""The emitter: configs/*.toml -> generated/ (CasADi C functions plus one problem descriptor per variant).

A pipeline of named steps, run for every config and both controllers:

  1. load and certify the config; refuse a horizon below the stabilizing horizon (unless allowed),
  2. build the OCP (ocp.py) and rename its functions with the variant prefix,
  3. let CasADi's CodeGenerator write <variant>_functions.{c,h},
  4. write the descriptor qn_problem_<variant>.{c,h}: data only (dims, bounds, u_init, options,
     certificate, digest) and pointers to the generated functions,
  5. write manifest.json, and move the whole directory into place at once.

With merge (`quadnmpc codegen --config F`), the variants of the given configs are added or
replaced and every other variant of the existing directory is kept (its files copied over), so the
manifest describes the union.

Nothing here knows Ipopt's C API: the runtime in c_runtime/ applies the descriptor's data.
The output is deterministic: the same inputs give byte-identical files.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import shutil
import tempfile
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from . import config as config_mod
from .certificate import certified_stable, decrease_alpha, enforced, verdict_line, verdicts, weight_limit_gains
from .config import CONTROLLERS, NU, NX, Config
from .ocp import IPOPT_OPTIONS, MODEL_CONSTANTS, N_THETA, START_OPTIONS, Ocp, build, hover_linearisation, transcribe

# The C type of casadi_int in every generated file; quadnmpc.h's qn_casadi_int must agree (the
# descriptor's function-pointer initialisers fail to compile otherwise).
CASADI_INT = "int"
# Bumped when the layout of struct qn_problem changes; quadnmpc.h's QN_ABI_VERSION must agree.
ABI_VERSION = 5
# The functions of a transcription (ocp.Transcription.functions): those Ipopt evaluates, the Euler
# model (plants, examples, the cold start) and the stage cost (the runtime's decrease ratio).
FUNCTIONS = ("nlp_f", "nlp_grad_f", "nlp_g", "nlp_jac_g", "nlp_hess_l", "dyn_disc", "stage_cost")
# Every generated symbol starts with it, so a firmware's own CasADi code cannot clash with ours.
SYMBOL_PREFIX = "qn_gen_"
MANIFEST = "manifest.json"
# Sources whose hash the manifest records: a change there makes generated/ stale.
MODEL_SOURCES = ("model.py", "ocp.py", "emit.py")  # config changes that matter change the digest
CONTROLLER_ENUM = {"proposed": "QN_CONTROLLER_PROPOSED", "terminal": "QN_CONTROLLER_TERMINAL"}


class CodegenError(ValueError):
    """Code generation refused or failed; the message is one line."""


class UnstableHorizonError(CodegenError):
    """The configured horizon is below the certificate's stabilizing horizon."""


@dataclass(frozen=True)
class Variant:
    cfg: Config
    controller: str

    @property
    def name(self) -> str:
        return self.cfg.variant(self.controller)


# ---- step 1: configs and certificates ----------------------------------------------------------

def check_stable(cfg: Config, allow_unstable: bool) -> None:
    """Refuse a horizon the config's certificate method ([certificate] method) does not cover
    (Theorem 1 needs N >= stabilizing horizon); the refusal also gives the other method's verdict."""
    method = cfg.certificate.method
    sh = enforced(cfg).stabilizing_horizon
    if allow_unstable or (sh is not None and cfg.horizon >= sh):
        return
    other = "; ".join(verdict_line(v) for m, v in verdicts(cfg).items() if m != method)
    why = "no stabilizing horizon found" if sh is None else \
        f"horizon N = {cfg.horizon} is below the stabilizing horizon {sh}"
    raise UnstableHorizonError(f"{cfg.source}: {why} of the {method} certificate ({other}; "
                               "use --allow-unstable to generate anyway)")


# ---- step 2: functions with the variant prefix -------------------------------------------------

def renamed(f: ca.Function, name: str) -> ca.Function:
    """The same SX function under another name (CasADi's `prefix` only renames internal symbols)."""
    args = f.sx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


def check_layout(o: Ocp) -> None:
    """The runtime (c_runtime/src/layout.c) indexes w as [X_0, U_0, ..., U_{N-1}, X_N] and p as
    [x0, x_ref_0..x_ref_N]; stop here if ocp.py ever changes that."""
    lay, stage = o.layout, NX + NU
    ok = lay.stage == stage and lay.n_w == lay.horizon * stage + NX and lay.n_g == (lay.horizon + 1) * NX \
        and lay.n_p == (lay.horizon + 2) * NX + N_THETA
    ok = ok and all(lay.x(k) == slice(k * stage, k * stage + NX) for k in range(lay.horizon + 1))
    ok = ok and all(lay.u(k) == slice(k * stage + NX, (k + 1) * stage) for k in range(lay.horizon))
    if not ok:
        raise CodegenError("ocp.Layout no longer matches the stage-interleaved layout of c_runtime/src/layout.c")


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


def write_functions(fs: FunctionSet, out: Path) -> list[Path]:
    """CasADi's C for one function set, every symbol under the set's prefix."""
    functions = transcribe(fs.controller, fs.horizon).functions()
    cg = ca.CodeGenerator(f"{fs.name}.c", {"prefix": f"{fs.name}_", "with_header": True,
                                           "casadi_int": CASADI_INT, "casadi_real": "double"})
    for k in FUNCTIONS:
        cg.add(renamed(functions[k], fs.symbol(k)))
    cg.generate(str(out) + os.sep)
    return [out / f"{fs.name}.c", out / f"{fs.name}.h"]


# ---- step 4: the descriptor --------------------------------------------------------------------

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
        f"  .casadi_version = {c_string(ca.__version__)},",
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
        f"  .default_options = {{.tol = {c_double(s.tol)}, .max_iter = {s.max_iter}, "
        f".max_cpu_time = {c_double(s.max_cpu_time)}, .deadline_s = {c_double(s.deadline_s)}, "
        f".print_level = {s.print_level}, "
        f".linear_solver = QN_LINEAR_SOLVER_{s.linear_solver.upper()}, "
        f".decrease_alpha = {c_double(decrease_alpha(cfg))}}},",
        *(line for name, table in tables.items()
          for line in (f"  .{name} = {name},", f"  .n_{name} = {len(table)},")),
        f"  .alpha_N = {c_double(cert.alpha_N)},",
        f"  .stabilizing_horizon = {sh if sh is not None else 0},",
        f"  .certified_stable = {1 if certified_stable(cfg) else 0},",
        f"  .certificate_method = {c_string(cert.method)},",
        f"  .certificates = {{{', '.join(certificate_entry(x) for x in verdicts(cfg).values())}}},",
    ]
    fields += [f"  .{k} = {function_entry(fs, k)}," for k in FUNCTIONS]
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
        " * q (8), r (3), T (64, row-major; zero for the proposed controller), then the model's",
        f" * {', '.join(MODEL_CONSTANTS)} */",
        c_array("theta", o.theta),
        "/* (11) linearised at hover, row-major: qn_set_weights solves its Riccati equation anew */",
        c_array("hover_a", A.ravel()), c_array("hover_b", B.ravel()),
        "/* the weight condition (16): r_i <= gain_i q_(6,7,8 for i = 1,2,3) */",
        c_array("weight_limit_gain", np.array(weight_limit_gains(cfg, cfg.certificate.sigma))),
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


# ---- step 5: manifest and the move into place --------------------------------------------------

def sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def generator_stamp() -> dict:
    """What the generated files depend on besides the configs: kept variants must share it."""
    src = Path(__file__).resolve().parent
    return {
        "generator": "quadnmpc.codegen.emit",
        "abi_version": ABI_VERSION,
        "casadi_version": ca.__version__,
        "casadi_int": CASADI_INT,
        "model_sources": {name: sha256(src / name) for name in MODEL_SOURCES},
        "ipopt_options": dict(sorted(IPOPT_OPTIONS.items())),
        "start_options": {k: dict(sorted(v.items())) for k, v in START_OPTIONS.items()},
    }


def variant_entry(v: Variant, o: Ocp, out: Path) -> dict:
    """The manifest's record of one variant; config_path is relative to the output directory, so a
    folder that moves with its configs stays valid (and the repository's manifest is the same on
    every machine)."""
    cert = enforced(v.cfg)
    return {
        "name": v.name, "config": Path(v.cfg.source).name,
        "config_path": os.path.relpath(Path(v.cfg.source).resolve(), out.resolve()), "controller": v.controller,
        "digest": v.cfg.digest, "horizon": o.layout.horizon, "delta": v.cfg.delta,
        "nx": NX, "nu": NU, "n_w": o.layout.n_w, "n_g": o.layout.n_g, "n_p": o.layout.n_p,
        "certificate_method": cert.method, "alpha_N": cert.alpha_N,
        "stabilizing_horizon": cert.stabilizing_horizon,
        "symbol": f"qn_problem_{v.name}", "functions": function_set(v).name,
    }


def manifest(entries: list[dict], files: list[Path]) -> dict:
    return {**generator_stamp(), "variants": sorted(entries, key=lambda e: e["name"]),
            "files": {p.name: sha256(p) for p in sorted(files)}}


def read_manifest(out: Path) -> dict | None:
    """The manifest of an existing output directory, or None when there is none."""
    try:
        return json.loads((out / MANIFEST).read_text())
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        raise CodegenError(f"{out / MANIFEST}: cannot read: {e}") from None


def kept_variants(out: Path, replaced: set[str]) -> list[dict]:
    """The existing directory's variants that this run does not regenerate; they must come from the
    same generator (ABI, CasADi, model sources), else they could not link with the new ones."""
    old = read_manifest(out)
    if old is None:
        return []
    kept = [e for e in old.get("variants", []) if e["name"] not in replaced]
    stamp = generator_stamp()
    if kept and any(old.get(k) != stamp[k] for k in stamp):
        raise CodegenError(f"{out}: its variants {', '.join(e['name'] for e in kept)} were written by another "
                           "codegen (ABI, CasADi or model sources differ): regenerate them as well (one --config "
                           "each) or write to another --out")
    return kept


def is_generated_dir(out: Path) -> bool:
    """Only a directory this emitter wrote (or an empty one) may be replaced."""
    if not out.exists():
        return True
    if not out.is_dir():
        return False
    entries = [p for p in out.iterdir() if p.name != ".gitkeep"]
    return not entries or (out / MANIFEST).is_file()


def replace_dir(tmp: Path, out: Path) -> None:
    """Swap the finished directory into place: two renames, so `out` is never half-written."""
    old = None
    if out.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{out.name}.old-", dir=out.parent))
        old.rmdir()
        os.replace(out, old)
    try:
        os.replace(tmp, out)
    except OSError:
        if old is not None:
            os.replace(old, out)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def generate(config_paths: list[Path], out: Path, allow_unstable: bool = False, merge: bool = False) -> list[Path]:
    """Write generated/ for every config and both controllers; returns the files written (under out).
    merge: keep the existing directory's other variants (quadnmpc codegen --config)."""
    out = Path(out)
    cfgs = [config_mod.load(p) for p in config_paths]                       # step 1
    if not cfgs:
        raise CodegenError("no config to generate")
    names = [c.name for c in cfgs]
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if names.count(n) > 1})
        raise CodegenError(f"two configs give the same variant names ({', '.join(twice)}): "
                           "give one of them another `name` key")
    for cfg in cfgs:
        check_stable(cfg, allow_unstable)
    if not is_generated_dir(out):
        raise CodegenError(f"{out}: exists and was not written by codegen (no {MANIFEST}); refusing to replace it")
    kept = kept_variants(out, {c.variant(k) for c in cfgs for k in CONTROLLERS}) if merge else []

    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.tmp-", dir=out.parent))
    try:
        entries: list[dict] = []
        files: list[Path] = []
        sets: set[str] = set()
        for cfg in cfgs:
            for controller in CONTROLLERS:
                v = Variant(cfg, controller)
                o = build(cfg, controller)                                  # step 2
                check_layout(o)
                if function_set(v).name not in sets:                        # step 3
                    sets.add(function_set(v).name)
                    files += write_functions(function_set(v), tmp)
                files += write_descriptor(v, o, tmp)                        # step 4
                entries.append(variant_entry(v, o, out))
        for e in kept:  # their descriptors, and their function sets unless just written
            names = [f"qn_problem_{e['name']}"] + ([] if e["functions"] in sets else [e["functions"]])
            sets.add(e["functions"])
            for stem in names:
                for ext in (".c", ".h"):
                    files.append(Path(shutil.copy2(out / f"{stem}{ext}", tmp / f"{stem}{ext}")))
            entries.append(e)
        man = manifest(entries, files)                                      # step 5
        (tmp / MANIFEST).write_text(json.dumps(man, indent=2, sort_keys=True) + "\n")
        files.append(tmp / MANIFEST)
        for p in files:
            os.chmod(p, 0o644)
        os.chmod(tmp, 0o755)
        replace_dir(tmp, out)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return [out / p.name for p in files]
