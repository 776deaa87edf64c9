"""The package's imports go one way (cli -> studies/campaign/hil -> flight -> logs -> codegen/pybind)
and no two modules import each other, even lazily or for type hints only: read from the source with
ast, so a new upward import fails here before it becomes a cycle."""
from __future__ import annotations

import ast
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
# the folders of the one package (pyproject's package-dir)
FOLDERS = {"quadnmpc": ROOT / "quadnmpc", "quadnmpc.codegen": ROOT / "codegen", "quadnmpc.pybind": ROOT / "pybind"}
# a subpackage may import its own modules and those of a lower rank only
RANK = {"__main__": -1, "cli": 0, "studies": 1, "campaign": 1, "hil": 1, "flight": 2, "logs": 3,
        "codegen": 4, "pybind": 4, "__init__": 5}
ALSO = {("pybind", "codegen")}  # the C library's face speaks in codegen's Config and Solution


def modules() -> dict[str, Path]:
    found: dict[str, Path] = {}
    for package, folder in FOLDERS.items():
        for path in folder.rglob("*.py"):
            parts = path.relative_to(folder).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            if package == "quadnmpc" and parts and parts[0] in ("codegen", "pybind"):
                continue
            found[".".join((package, *parts))] = path
    return found


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package's modules that `name` imports anywhere in its source (functions and
    TYPE_CHECKING blocks included)."""
    is_package = path.name == "__init__.py"
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = name.split(".")[: len(name.split(".")) - node.level + is_package]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            targets = [f"{stem}.{a.name}" if f"{stem}.{a.name}" in known else stem for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def subpackage(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else "__init__"


GRAPH = {m: imports(m, p, modules()) for m, p in modules().items()}


def test_the_graph_is_read():
    assert "quadnmpc.logs.schema" in GRAPH["quadnmpc.logs.writer"]
    assert "quadnmpc.codegen.config" in GRAPH["quadnmpc.flight.closed_loop"]
    assert "quadnmpc.pybind.controller" in GRAPH["quadnmpc.flight.backends"]  # a lazy import counts
    assert set(RANK) >= {subpackage(m) for m in GRAPH}, "a new subpackage needs its rank here"


@pytest.mark.parametrize("module", sorted(GRAPH))
def test_imports_go_down(module: str):
    mine = subpackage(module)
    upward = [t for t in sorted(GRAPH[module]) if subpackage(t) != mine
              and RANK[subpackage(t)] <= RANK[mine] and (mine, subpackage(t)) not in ALSO]
    assert not upward, f"{module} imports {upward}: imports go cli -> studies/campaign/hil -> flight -> logs -> codegen/pybind"


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components of more than one node."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def test_no_import_cycle():
    assert not cycles(GRAPH), f"modules that import each other: {cycles(GRAPH)}"


def test_a_cycle_would_be_found(tmp_path: Path):
    """The walk sees a lazy import inside a function (what hid writer <-> reader)."""
    a, b = tmp_path / "a.py", tmp_path / "b.py"
    a.write_text("from .b import x\n")
    b.write_text("def f():\n    from .a import y\n")
    known = {"p.a": a, "p.b": b}
    graph = {m: imports(m, known[m], known) for m in known}
    assert graph == {"p.a": {"p.b"}, "p.b": {"p.a"}} and cycles(graph) == [["p.a", "p.b"]]


def c_calls() -> dict[str, set[str]]:
    """Which runtime file calls which (the qn_ symbols each object uses and the file defining them)."""
    # an object whose source is gone (a file split or renamed since the last build) is left out
    objects = sorted(o for o in (ROOT / "build/obj/runtime").glob("*.o")
                     if (ROOT / "c_runtime/src" / o.name.removesuffix(".o")).exists())
    assert len(objects) > 8, "build the library first (make build)"
    defined: dict[str, str] = {}
    used: dict[str, set[str]] = {}
    for o in objects:
        name = o.name.removesuffix(".o")
        out = subprocess.run(["nm", "--format=posix", str(o)], capture_output=True, text=True, check=True).stdout
        rows = [line.split() for line in out.splitlines() if len(line.split()) >= 2]
        used[name] = {r[0] for r in rows if r[1] == "U" and r[0].startswith("qn_")}
        defined.update({r[0]: name for r in rows if r[1] in "TDRB" and r[0].startswith("qn_")})
    return {f: {defined[s] for s in u if s in defined and defined[s] != f} for f, u in used.items()}


@pytest.mark.skipif(shutil.which("nm") is None, reason="binutils' nm is not installed")
def test_no_call_cycle_in_the_c_runtime():
    """The runtime's files call down their stack (solve.c -> ipopt_app.cpp -> callbacks.c -> layout.c),
    never back up: a file that calls one that calls it is one file in two."""
    calls = c_calls()
    assert "cold_start.c" in calls["solve.c"] and "callbacks.c" in calls["ipopt_app.cpp"]
    assert not cycles(calls), f"runtime files that call each other: {cycles(calls)}"


HAND_WRITTEN = ("quadnmpc/**/*.py", "codegen/*.py", "pybind/*.py", "bench/*.py", "bench/*.c", "c_runtime/src/*",
                "c_runtime/include/*.h", "c_runtime/examples/*.[ch]")
MAX_LINES = 400
# Over the bar, with the reason; an entry that is no longer over it fails too.
KNOWN_LONG: dict[str, str] = {}


def test_small_files():
    """No hand-written source over 400 lines (tests aside): a longer one holds more than one job."""
    sizes = {str(p.relative_to(ROOT)): len(p.read_text().splitlines())
             for pattern in HAND_WRITTEN for p in ROOT.glob(pattern) if p.is_file()}
    assert len(sizes) > 50
    long = {f for f, n in sizes.items() if n > MAX_LINES}
    assert long <= set(KNOWN_LONG), {f: sizes[f] for f in long - set(KNOWN_LONG)}
    assert set(KNOWN_LONG) <= long, f"no longer over {MAX_LINES} lines: drop from KNOWN_LONG {set(KNOWN_LONG) - long}"
