"""The controller node of a HIL run as a child process: qn_hil_node, or the aarch64 build of it
under qemu-aarch64. Started in its own session (a Ctrl-C at the terminal reaches the CLI,
which stops the node), it dies with its parent (PR_SET_PDEATHSIG, and EOF on its stdin), and
`stop` ends it with SIGTERM (SIGKILL if it does not go).

The native node is $QN_HIL_NODE, else the one bundled with the package (a wheel's
quadnmpc/pybind/bin/qn_hil_node), else BUILD/bin/qn_hil_node of a build tree the caller names (the
CLI: ./build). The aarch64 node runs as `$QN_QEMU -L SYSROOT -E LD_LIBRARY_PATH=DIRS NODE ...`, with
QN_QEMU (default qemu-aarch64), QN_AARCH64_BUILD (default BUILD/aarch64: bin/qn_hil_node and
sysroot/ inside) and QN_AARCH64_LIBRARY_PATH (default: the sysroot's multiarch library folders).
"""
from __future__ import annotations

import contextlib
import importlib.resources
import os
import select
import shutil
import signal
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType

from ..codegen.config import Config
from ..flight.backends import Weights
from ..pybind.library import build_command, build_dir
from .protocol import REQUEST, reply_size

NODES = ("native", "aarch64")
# the node a wheel bundles, beside the cffi extension
BUNDLED_NODE = Path(str(importlib.resources.files("quadnmpc.pybind") / "bin" / "qn_hil_node"))
START_TIMEOUT_S = 60.0  # to the first stdout line; qemu and a cold Ipopt start take a while
STOP_TIMEOUT_S = 5.0


class NodeError(RuntimeError):
    """The node could not start, or exited while flying; the message is one line."""


class NodeMissing(ValueError):
    """The asked-for node is not built; the CLI prints the message and exits with code 2."""


@dataclass(frozen=True)
class Hello:
    """The node's first stdout line."""
    port: int
    variant: str
    horizon: int
    delta: float
    digest: str
    ipopt: str
    request_size: int
    reply_size: int
    statuses: tuple[str, ...]

    @classmethod
    def parse(cls, line: str) -> Hello:
        words = line.split()
        if not words or words[0] != "qn_hil_node":
            raise NodeError(f"the node's first line is not its greeting: {line.strip()!r}")
        kv = dict(w.split("=", 1) for w in words[1:] if "=" in w)
        try:
            return cls(port=int(kv["port"]), variant=kv["variant"], horizon=int(kv["horizon"]),
                       delta=float(kv["delta"]), digest=kv["digest"], ipopt=kv["ipopt"],
                       request_size=int(kv["request_size"]), reply_size=int(kv["reply_size"]),
                       statuses=tuple(kv["statuses"].split(",")))
        except (KeyError, ValueError) as e:
            raise NodeError(f"the node's greeting lacks or garbles {e}: {line.strip()!r}") from None


def native_node(build: Path | None) -> Path:
    """$QUADNMPC_BUILD/bin/qn_hil_node, $QN_HIL_NODE, the bundled node, or BUILD/bin/qn_hil_node;
    NodeMissing when none exists."""
    if (own := build_dir()) is not None:  # QUADNMPC_BUILD: a library of one's own (pybind/library.py)
        build = own
    elif "QN_HIL_NODE" in os.environ:
        found = Path(os.environ["QN_HIL_NODE"])
        if not found.is_file():
            raise NodeMissing(f"QN_HIL_NODE={found}: no such file")
        if not os.access(found, os.X_OK):
            raise NodeMissing(f"QN_HIL_NODE={found}: not executable")
        return found
    elif BUNDLED_NODE.is_file():
        return BUNDLED_NODE
    if build is not None and (build / "bin" / "qn_hil_node").is_file():
        return build / "bin" / "qn_hil_node"
    if own is not None:  # the bundled node serves the bundled library only
        raise NodeMissing(f"no {own / 'bin' / 'qn_hil_node'} (QUADNMPC_BUILD={own}): run `{build_command()}`")
    where = f" nor {build / 'bin' / 'qn_hil_node'}" if build is not None else ""
    raise NodeMissing(f"no qn_hil_node: none bundled with this package{where}; run `make build` in the checkout, "
                      "or set QN_HIL_NODE")


def aarch64_build(build: Path | None) -> Path:
    if "QN_AARCH64_BUILD" in os.environ:
        return Path(os.environ["QN_AARCH64_BUILD"])
    if build is None:
        raise NodeMissing("no aarch64 build: set QN_AARCH64_BUILD (the folder of `make cross ARCH=aarch64`)")
    return build / "aarch64"


def aarch64_library_path(sysroot: Path) -> str:
    default = ":".join(str(sysroot / d) for d in (
        "lib/aarch64-linux-gnu", "usr/lib/aarch64-linux-gnu", "usr/lib/aarch64-linux-gnu/lapack",
        "usr/lib/aarch64-linux-gnu/blas", "lib", "usr/lib"))
    return os.environ.get("QN_AARCH64_LIBRARY_PATH", default)


def node_command(kind: str, build: Path | None = None) -> list[str]:
    """The command line that runs the node binary (without its arguments); `build`: a build tree
    to fall back on (native: BUILD/bin, aarch64: BUILD/aarch64)."""
    if kind == "native":
        return [str(native_node(build))]
    if kind == "aarch64":
        cross = aarch64_build(build)
        binary, sysroot = cross / "bin" / "qn_hil_node", cross / "sysroot"
        if not binary.exists():
            raise NodeMissing(f"the aarch64 node {binary} is not built: run `make cross ARCH=aarch64` first")
        qemu = os.environ.get("QN_QEMU", "qemu-aarch64")
        if shutil.which(qemu) is None:
            raise NodeMissing(f"{qemu} is not installed (Debian: apt-get install qemu-user); "
                              "set QN_QEMU to another emulator")
        return [qemu, "-L", str(sysroot), "-E", f"LD_LIBRARY_PATH={aarch64_library_path(sysroot)}", str(binary)]
    raise NodeMissing(f"--node must be one of {', '.join(NODES)} (got {kind!r})")


def node_arguments(cfg: Config, controller: str, deadline_s: float, weights: Weights = None) -> list[str]:
    """The variant of (cfg, controller) and the config's [solver] options; deadline_s per solve;
    run-time weights. (decrease_ok is the plant side's: the reply carries the ratio.)"""
    s = cfg.solver
    tuned = ["--weights", ",".join(repr(float(w)) for w in weights)] if weights is not None else []
    return ["--variant", cfg.variant(controller), "--deadline", repr(deadline_s), "--tol", repr(s.tol),
            "--max-iter", str(s.max_iter), "--max-cpu-time", repr(s.max_cpu_time),
            "--linear-solver", s.linear_solver, "--observer", "1" if cfg.observer.enabled else "0", *tuned,
            "--watch-stdin"]


class NodeProcess:
    """One running node; a context manager that always stops it."""

    def __init__(self, kind: str, cfg: Config, controller: str, deadline_s: float, build: Path | None = None,
                 weights: Weights = None) -> None:
        self.kind = kind
        self._command = node_command(kind, build) + node_arguments(cfg, controller, deadline_s, weights)
        self._stderr = tempfile.TemporaryFile(mode="w+b")
        self.proc = subprocess.Popen(self._command, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=self._stderr, start_new_session=True)
        try:
            self.hello = Hello.parse(self._first_line())
            self._check(cfg, controller)
        except BaseException:
            self.stop()
            raise

    def _first_line(self) -> str:
        assert self.proc.stdout is not None
        ready, _, _ = select.select([self.proc.stdout], [], [], START_TIMEOUT_S)
        line = self.proc.stdout.readline().decode(errors="replace") if ready else ""
        if not line:
            self.proc.poll()
            raise NodeError(f"the {self.kind} node did not start: {self.describe_exit()}")
        return line

    def _check(self, cfg: Config, controller: str) -> None:
        h = self.hello
        if h.request_size != REQUEST.size or h.reply_size != reply_size(h.horizon + 1):
            raise NodeError(f"the node's packets ({h.request_size}, {h.reply_size} bytes) are not this "
                            f"plant's ({REQUEST.size}, {reply_size(h.horizon + 1)}): rebuild it")
        if h.digest != cfg.digest:
            raise NodeError(f"the node's {h.variant} was generated from another config (digest differs): "
                            "run `make codegen build`")
        if h.horizon != cfg.horizon:
            raise NodeError(f"the node's {h.variant} has N = {h.horizon}, the config N = {cfg.horizon}")

    @property
    def pid(self) -> int:
        return self.proc.pid

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stderr_tail(self) -> str:
        self._stderr.seek(0)
        lines = self._stderr.read().decode(errors="replace").strip().splitlines()
        return lines[-1] if lines else ""

    def describe_exit(self) -> str:
        """One line: how the node ended and the last thing it said."""
        rc = self.proc.returncode
        how = "is still running" if rc is None else (
            f"was killed by signal {-rc}" if rc < 0 else f"exited with code {rc}")
        tail = self.stderr_tail()
        return f"{self.kind} node (pid {self.pid}) {how}" + (f": {tail}" if tail else "")

    def stop(self) -> None:
        """SIGTERM, then SIGKILL after STOP_TIMEOUT_S; then reap it. Safe to call twice."""
        if self.alive():
            with contextlib.suppress(OSError):  # it has gone already
                self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(STOP_TIMEOUT_S)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(OSError):  # it has gone already
                    self.proc.kill()
                self.proc.wait()
        for f in (self.proc.stdin, self.proc.stdout):
            if f is not None:
                with contextlib.suppress(OSError):  # it has gone already
                    f.close()

    def __enter__(self) -> NodeProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.stop()
        self._stderr.close()
