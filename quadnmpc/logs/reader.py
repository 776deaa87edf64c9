"""Reading a quadnmpc MCAP run log from the file alone (read_run; scan_file reads records up to the
first damage, for recovery.py too). What a log holds is schema.py's."""
from __future__ import annotations

import json
import os
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import zstandard
from foxglove_schemas_protobuf.PosesInFrame_pb2 import PosesInFrame
from google.protobuf.message import DecodeError
from mcap.exceptions import McapError
from mcap.records import Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk

from .schema import (HIL_FLOATS, HIL_TOPIC, HORIZON_TOPIC, PART, STEP_FLOAT_ARRAYS, STEP_FLOATS, STEP_TOPIC,
                          LogError)


# ---- reading ----------------------------------------------------------------------------------

@dataclass
class Scan:
    """The records of a file read in order up to its end or to the first damage."""
    header: bool = False
    complete: bool = False  # the footer and the closing magic were read
    damage: str | None = None
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)

    def add(self, record: Any) -> None:
        # The first definition wins: the summary's copies of schemas and channels have no CRC.
        if isinstance(record, Schema):
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)
        elif isinstance(record, Message):
            self.messages.append(record)
        elif isinstance(record, Metadata):
            self.metadata.append(record)

    def topic_messages(self, topic: str) -> list[Message]:
        ids = {c.id for c in self.channels.values() if c.topic == topic}
        return [m for m in self.messages if m.channel_id in ids]


# What damage looks like to the reader: short reads, bad lengths, bad CRCs, undecodable chunks, and a
# damaged length inside a chunk that mcap's reader tries to allocate (MemoryError).
DAMAGE = (McapError, ValueError, struct.error, zstandard.ZstdError, MemoryError)


def _describe(e: BaseException) -> str:
    return f"{type(e).__name__}: {e}" if str(e) else type(e).__name__


def scan_file(path: Path) -> Scan:
    """Read records in order; a chunk counts only if its CRC checks, and the whole data section is
    checked against the CRC at its end."""
    scan = Scan()
    try:
        f = open(path, "rb")
    except OSError as e:
        raise LogError(f"cannot read {path}: {e.strerror or e}") from None
    with f:
        size = os.fstat(f.fileno()).st_size
        reader = StreamReader(f, emit_chunks=True, validate_crcs=True, record_size_limit=size)
        try:
            for record in reader.records:
                if isinstance(record, Header):
                    scan.header = True
                elif isinstance(record, Chunk):
                    for r in breakup_chunk(record, validate_crc=True):
                        scan.add(r)
                else:
                    scan.add(record)
            scan.complete = True  # the reader stops only after the footer and the closing magic
        except DAMAGE as e:
            scan.damage = _describe(e)
    return scan


@dataclass(frozen=True)
class RunData:
    """A run read back from its log: metadata records by name, and one dict per step."""
    path: Path
    metadata: dict[str, dict[str, str]]
    steps: list[dict[str, Any]]
    links: list[dict[str, Any]] = field(default_factory=list)  # /hil/link, HIL runs only

    @property
    def run(self) -> dict[str, str]:
        return self.metadata.get("run", {})

    @property
    def result(self) -> dict[str, str] | None:
        return self.metadata.get("result")

    def array(self, key: str) -> np.ndarray:
        """One step field stacked over the steps, e.g. array("x") is (K, 8)."""
        return np.array([s[key] for s in self.steps], float)


def _step_from_json(data: bytes, positions: np.ndarray) -> dict[str, Any]:
    d = json.loads(data)
    d.setdefault("disturbance", [0.0, 0.0, 0.0])  # logs written before the observer: d = 0
    d.setdefault("attitude_bias", [0.0, 0.0])  # logs written before the attitude bias: b = 0
    for key in STEP_FLOAT_ARRAYS:
        d[key] = np.array([np.nan if v is None else v for v in d[key]], float)
    for key in STEP_FLOATS:  # .get: logs written before stage_cost was logged read it as NaN
        d[key] = np.nan if d.get(key) is None else float(d[key])
    d.setdefault("consecutive_fallbacks", 0)  # logs written before it was logged
    d.setdefault("decrease_ok", False)
    d.setdefault("kkt_ordering", "none")  # logs written before issue 21's diagnostics
    d.setdefault("inertia_corrections", 0)
    d["predicted_positions"] = positions
    return d


def _positions(data: bytes) -> np.ndarray:
    poses = PosesInFrame.FromString(data).poses
    return np.array([[p.position.x, p.position.y, p.position.z] for p in poses], float).reshape(-1, 3)


def _run_data(path: Path, scan: Scan) -> RunData:
    metadata = {m.name: dict(m.metadata) for m in scan.metadata}
    if "run" not in metadata:
        raise LogError(f"{path}: not a quadnmpc run log (no `run` metadata record)")
    horizons = {m.log_time: m.data for m in scan.topic_messages(HORIZON_TOPIC)}
    empty = np.zeros((0, 3))
    try:
        steps = [_step_from_json(m.data, _positions(horizons[m.log_time]) if m.log_time in horizons else empty)
                 for m in scan.topic_messages(STEP_TOPIC)]
    except (ValueError, KeyError, TypeError, DecodeError) as e:
        raise LogError(f"{path}: undecodable {STEP_TOPIC} message: {e}") from None
    try:
        links = [_link_from_json(m.data) for m in scan.topic_messages(HIL_TOPIC)]
    except (ValueError, KeyError, TypeError) as e:
        raise LogError(f"{path}: undecodable {HIL_TOPIC} message: {e}") from None
    return RunData(path, metadata, steps, links)


def _link_from_json(data: bytes) -> dict[str, Any]:
    d = json.loads(data)
    for key in HIL_FLOATS:
        d[key] = np.nan if d[key] is None else float(d[key])
    return d


def read_run(path: str | Path) -> RunData:
    """A complete log (finished, or an interrupted `.part`); a truncated, corrupted or foreign file
    raises LogError."""
    path = Path(path)
    scan = scan_file(path)
    if not scan.header:
        raise LogError(f"{path}: not an MCAP file")
    if not scan.complete:
        raise LogError(f"{path}: truncated or corrupted MCAP ({scan.damage}); "
                       f"`quadnmpc log recover {path}` salvages the intact steps")
    return _run_data(path, scan)
