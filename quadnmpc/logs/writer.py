"""Every closed-loop run as one MCAP file that Foxglove opens: the writer (RunLog). What goes in
is schema.py; reading a log back is reader.py, salvaging a killed writer's recovery.py.

Crash safety: the file is written as `<path>.part`; the open chunk is ended, flushed and fsynced at the
first step and then once per simulated second, so a killed process loses at most the last second.
`finish` closes the file and renames it; an exception inside `with` closes it as an interrupted
`.part`; recovery.recover salvages the intact prefix of a file whose writer was killed.
"""
from __future__ import annotations

import json
import os
from contextlib import suppress
from pathlib import Path
from types import TracebackType
from typing import Any

from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap_protobuf.schema import register_schema

from .mcap_file import McapFile, part_path
from .recovery import salvage
from .schema import (FLUSH_EVERY_S, HIL_SCHEMA, HIL_SCHEMA_NAME, HIL_TOPIC, HORIZON_TOPIC, STEP_SCHEMA,
                     STEP_SCHEMA_NAME, STEP_TOPIC, TF_TOPIC, LogError, Step, check_strings, dumps, foxglove_schema,
                     horizon_message, step_json, tf_message, to_ns, yaw_of)

class RunLog:
    """The MCAP log of one run, a StepSink of the closed loop. Use it as a context manager and call
    `finish(result)` at the end; see the module docstring for what survives a crash."""

    def __init__(self, path: str | Path, metadata: dict[str, str], flush_every_s: float = FLUSH_EVERY_S) -> None:
        check_strings(metadata)
        self.path = Path(path)
        if not self.path.name:  # '' (which Path reads as '.') or '/'; '..' is a directory, below
            raise LogError(f"cannot write {str(path)!r}: not a file name")
        if self.path.is_dir():
            raise LogError(f"cannot write {self.path}: is a directory")
        self.part = part_path(self.path)
        self._yaw = yaw_of(metadata)
        self._flush_every_ns = to_ns(flush_every_s)
        self._last_flush_ns: int | None = None
        self.steps = 0
        self._closed = False
        self._writing = False  # inside the writer: an exception now may leave half a record in memory
        self._out = McapFile(self.part)
        w = self._out.writer
        w.add_metadata("run", metadata)
        step_schema = w.register_schema(STEP_SCHEMA_NAME, SchemaEncoding.JSONSchema,
                                        json.dumps(foxglove_schema(STEP_SCHEMA)).encode())
        self._step = w.register_channel(STEP_TOPIC, MessageEncoding.JSON, step_schema)
        self._tf = w.register_channel(TF_TOPIC, MessageEncoding.Protobuf, register_schema(w, FrameTransform))
        self._horizon = w.register_channel(HORIZON_TOPIC, MessageEncoding.Protobuf, register_schema(w, PosesInFrame))
        self._link: int | None = None  # the /hil/link channel, registered by its first record
        self._out.file.flush()  # the header and the run record are on disk before the first step

    def write_link(self, t: float, record: dict[str, Any]) -> None:
        """One /hil/link record (HIL_SCHEMA) at simulated time t; write it after its step."""
        w = self._out.writer
        if self._link is None:
            schema = w.register_schema(HIL_SCHEMA_NAME, SchemaEncoding.JSONSchema,
                                       json.dumps(foxglove_schema(HIL_SCHEMA)).encode())
            self._link = w.register_channel(HIL_TOPIC, MessageEncoding.JSON, schema)
        w.add_message(self._link, to_ns(t), dumps({**record, "t": t}).encode(), to_ns(t))

    def write_step(self, rec: Step) -> None:
        t = to_ns(rec.t)
        tf = tf_message(rec, self._yaw).SerializeToString()
        horizon = horizon_message(rec, self._yaw).SerializeToString()
        step = json.dumps(step_json(rec), separators=(",", ":"), allow_nan=False).encode()
        w = self._out.writer
        self._writing = True
        # /control/step last: a step counted on it has its /tf and /horizon in this or an earlier chunk.
        w.add_message(self._tf, t, tf, t)
        w.add_message(self._horizon, t, horizon, t)
        w.add_message(self._step, t, step, t)
        self.steps += 1
        if self._last_flush_ns is None or t - self._last_flush_ns >= self._flush_every_ns:
            self._out.durable_flush()
            self._last_flush_ns = t
        self._writing = False

    def _close(self, result: dict[str, str]) -> None:
        self._closed = True
        self._out.writer.add_metadata("result", {"steps": str(self.steps), **result})
        self._out.close()

    def finish(self, result: dict[str, str]) -> Path:
        """Write the `result` record, close, and rename `<path>.part` to `<path>`."""
        if self._closed:
            raise ValueError(f"{self.part}: log already closed")
        check_strings(result)
        self._close({**result, "status": "finished"})
        try:
            os.replace(self.part, self.path)
        except OSError as e:
            raise LogError(f"cannot rename {self.part} to {self.path}: {e.strerror or e}") from None
        return self.path

    def __enter__(self) -> RunLog:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        if self._closed:
            return
        if exc_type is None:
            self.finish({})
            return
        # Keep the run as a complete `.part`; a failure to close must not hide the original exception.
        with suppress(OSError):
            if self._writing:
                self._salvage(exc_type.__name__)
            else:
                self._close({"status": "interrupted", "reason": exc_type.__name__})

    def _salvage(self, reason: str) -> None:
        """Interrupted inside the writer (Ctrl-C lands anywhere): sealing the open chunk could seal
        half a record, so keep what the file holds, the steps up to the last flush."""
        self._closed = True
        self._out.file.close()  # unfinished: only whole records were written to it
        salvage(self.part, reason)
