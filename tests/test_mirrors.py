"""What Python and C both spell must agree: the descriptor's ABI version, the blocks of theta, the
status names and the stage layout. One side changed alone fails here (the C side read from the
headers through the C preprocessor and from the built library)."""
from __future__ import annotations

import re
import shutil
import subprocess


from conftest import REPO, ensure_built
from quadnmpc.codegen import descriptor, observer, solution
from quadnmpc.codegen.ocp import N_THETA, THETA_BLOCKS, Layout, theta_slice

INCLUDE = REPO / "c_runtime" / "include"
ensure_built()
from quadnmpc.pybind import _ffi  # noqa: E402  # type: ignore[attr-defined]


def c_value(macro: str) -> int:
    """An integer macro of the public headers, expanded by the C preprocessor and evaluated."""
    cc = shutil.which("cc") or "gcc"
    src = f'#include "quadnmpc_problem.h"\nqn_value = {macro}\n'
    out = subprocess.run([cc, "-E", "-P", f"-I{INCLUDE}", "-"], input=src, capture_output=True, text=True,
                         check=True).stdout
    expr = re.search(r"qn_value = (.*)", out).group(1)
    assert re.fullmatch(r"[\d\s()+*-]+", expr), f"{macro} is not an integer expression: {expr}"
    return int(eval(expr))  # digits, + - * and parentheses only (checked above)


def test_the_abi_version():
    assert c_value("QN_ABI_VERSION") == descriptor.ABI_VERSION
    lib = _ffi.lib
    for name in dir(lib):
        if name.startswith("qn_problem_"):
            assert getattr(lib, name).abi_version == descriptor.ABI_VERSION, name


def test_the_blocks_of_theta():
    """codegen/ocp.py THETA_BLOCKS and the QN_THETA_<BLOCK> offsets of quadnmpc_problem.h."""
    for name, n in THETA_BLOCKS:
        assert c_value(f"QN_THETA_{name.upper()}") == theta_slice(name).start, name
    assert c_value("QN_N_THETA") == N_THETA == sum(n for _, n in THETA_BLOCKS)


def test_the_observer_state():
    """codegen/observer.py's state, estimate and noise and the QN_OBSERVER_* of quadnmpc_problem.h;
    the estimate [d, b] lies in the observer's state as in theta (observer.c copies it in one go)."""
    assert c_value("QN_OBSERVER_STATE") == observer.N_STATE
    assert c_value("QN_OBSERVER_D") == observer.D_SLICE.start == observer.ESTIMATE.start
    assert c_value("QN_OBSERVER_B") == observer.B_SLICE.start == observer.D_SLICE.stop
    assert c_value("QN_OBSERVER_ESTIMATE") == observer.ESTIMATE.stop - observer.ESTIMATE.start
    assert c_value("QN_OBSERVER_NOISE") == len(observer.OBSERVER_NOISE)
    assert theta_slice("b").start == theta_slice("d").stop


def test_the_status_names():
    """codegen/solution.py's statuses are the C library's that carry an input, word for word."""
    ffi, lib = _ffi.ffi, _ffi.lib
    c_names: dict[str, int] = {}
    code = 0
    while (word := ffi.string(lib.qn_status_string(code)).decode()) != "unknown":
        c_names[word] = code
        code += 1
    python = {v for k, v in vars(solution).items() if k.isupper() and isinstance(v, str)}
    assert python == {w for w, c in c_names.items() if lib.qn_status_has_input(c)}
    for word in python:
        enum = f"QN_{word.upper()}" if hasattr(lib, f"QN_{word.upper()}") else f"QN_ERR_{word.upper()}"
        assert getattr(lib, enum) == c_names[word], word
    assert set(solution.SOLVED) == {solution.OK, solution.ACCEPTABLE}


def test_the_stage_layout_is_the_descriptors():
    """Every descriptor in the library carries ocp.Layout's offsets (the runtime reads nothing else)."""
    lib = _ffi.lib
    variants = [n for n in dir(lib) if n.startswith("qn_problem_")]
    assert variants
    for name in variants:
        pr = getattr(lib, name)
        lay = Layout(pr.horizon)
        assert {k: getattr(pr.layout, k) for k in descriptor.layout_fields(lay)} == descriptor.layout_fields(lay), name
        assert (pr.n_w, pr.n_g, pr.n_p) == (lay.n_w, lay.n_g, lay.n_p)


def test_the_solver_options_refused_are_the_runtimes():
    """codegen/config.py SOLVER_OPTIONS (the config, the binding, the CLI) refuses exactly what
    qn_set_options refuses (options.c qn_options_valid), at the edges of every range."""
    from quadnmpc.codegen.config import SOLVER_OPTIONS
    ffi, lib = _ffi.ffi, _ffi.lib
    inf, nan = float("inf"), float("nan")
    edges = {"tol": [1e-8, 0.0, -1e-9, inf, nan], "max_iter": [0, -1, 100],
             "max_cpu_time": [1e-6, 0.0, -1.0, inf, nan], "deadline_s": [0.0, 1e-3, -1e-9, inf, nan],
             "print_level": [-1, 0, lib.QN_PRINT_LEVEL_MAX, lib.QN_PRINT_LEVEL_MAX + 1, 12],
             "decrease_alpha": [-5.0, 0.0, 1.0, 1.0 + 1e-12, inf, -inf, nan]}
    out = ffi.new("qn_solver **")
    assert lib.qn_create_status(ffi.addressof(lib, "qn_problem_paper_proposed"), ffi.NULL, out) == lib.QN_OK
    try:
        for key, values in edges.items():
            for v in values:
                o = ffi.new("qn_options *")
                assert lib.qn_get_options(out[0], o) == lib.QN_OK
                setattr(o, key, v)
                c_takes = lib.qn_set_options(out[0], o) == lib.QN_OK
                assert c_takes == (SOLVER_OPTIONS[key][0](v) is None), (key, v)
    finally:
        lib.qn_free(out[0])
