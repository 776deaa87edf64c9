"""The emitter: configs/*.toml -> generated/ (CasADi C functions plus one problem descriptor per variant).

A pipeline of named steps, run for every config and both controllers:

  1. load and certify the config; refuse a horizon below the stabilizing horizon (unless allowed),
  2. build the OCP (ocp.py); its layout goes into the descriptor, which the runtime reads,
  3. let CasADi's CodeGenerator write the function set of its (controller, N) once,
     qn_gen_<controller>_n<N>.{c,h}, every symbol under that prefix,
  4. write the descriptor qn_problem_<variant>.{c,h} (descriptor.py): data only (dims, bounds,
     u_init, options, certificate, digest) and pointers to the set's functions,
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
import os
import shutil
import tempfile
from pathlib import Path

import casadi as ca

from . import config as config_mod
from .certificate import enforced, verdict_line, verdicts
from .config import CONTROLLERS, NU, NX, Config
from .descriptor import (ABI_VERSION, FUNCTIONS, CodegenError, FunctionSet, Variant, function_set,
                         write_descriptor)
from .ocp import IPOPT_OPTIONS, START_OPTIONS, Ocp, build, transcribe

# The C type of casadi_int in every generated file; quadnmpc_problem.h's qn_casadi_int must agree
# (the descriptor's function-pointer initialisers fail to compile otherwise).
CASADI_INT = "int"
MANIFEST = "manifest.json"
# Sources whose hash the manifest records: every module of codegen/ whose code reaches a descriptor
# (emit.py and what it imports: the descriptor's writer, the config's parsing and defaults, the
# model, the observer, the OCP, the certificate's alpha_N and (16) gains, the Riccati T and cold-start gain). A
# change there, or in a config's descriptor_digest, makes generated/ stale (stale();
# tests/test_emit.py checks the list against emit.py's imports).
MODEL_SOURCES = ("certificate.py", "checks.py", "config.py", "descriptor.py", "emit.py", "model.py", "observer.py",
                 "ocp.py", "riccati.py")


class UnstableHorizonError(CodegenError):
    """The configured horizon is below the certificate's stabilizing horizon."""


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


# ---- step 3: the functions, under the set's prefix --------------------------------------------------

def renamed(f: ca.Function, name: str) -> ca.Function:
    """The same SX function under another name (CasADi's `prefix` only renames internal symbols)."""
    args = f.sx_in()
    return ca.Function(name, args, f.call(args), f.name_in(), f.name_out())


def write_functions(fs: FunctionSet, out: Path) -> list[Path]:
    """CasADi's C for one function set, every symbol under the set's prefix."""
    functions = transcribe(fs.controller, fs.horizon).functions()
    cg = ca.CodeGenerator(f"{fs.name}.c", {"prefix": f"{fs.name}_", "with_header": True,
                                           "casadi_int": CASADI_INT, "casadi_real": "double"})
    for k in FUNCTIONS:
        cg.add(renamed(functions[k], fs.symbol(k)))
    cg.generate(str(out) + os.sep)
    return [out / f"{fs.name}.c", out / f"{fs.name}.h"]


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
        "digest": v.cfg.digest, "descriptor_digest": v.cfg.descriptor_digest,
        "horizon": o.layout.horizon, "delta": v.cfg.delta,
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


def stale(out: Path, config_paths: list[Path], sources: Path | None = None) -> list[str]:
    """Why `out` is not what generate(config_paths, out) would write now, one reason a line, without
    generating: its manifest's ABI, CasADi, source hashes (of `sources`, default codegen/) and each
    config's variants with their descriptor_digest. [] when it is up to date."""
    try:
        man = json.loads((Path(out) / MANIFEST).read_text())
    except (OSError, ValueError):
        return [f"{out}: no readable {MANIFEST}"]
    src = sources or Path(__file__).resolve().parent
    why = [f"{k} {man.get(k)} (now {now})" for k, now in
           (("abi_version", ABI_VERSION), ("casadi_version", ca.__version__)) if man.get(k) != now]
    recorded = man.get("model_sources", {})
    why += [f"{name} changed" for name in MODEL_SOURCES
            if not (src / name).is_file() or recorded.get(name) != sha256(src / name)]
    variants = {v.get("name"): v for v in man.get("variants", [])}
    for path in config_paths:
        cfg = config_mod.load(path)
        for controller in CONTROLLERS:
            name = cfg.variant(controller)
            if name not in variants:
                why.append(f"{name}: not generated")
            elif variants[name].get("descriptor_digest") != cfg.descriptor_digest:
                why.append(f"{name}: {path} changed since it was generated")
    return why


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
