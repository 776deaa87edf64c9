"""Salvaging a log whose writer was killed: the intact prefix of the file as a new, valid MCAP
(recover), and the writer's own salvage when it is interrupted inside a record (salvage)."""
from __future__ import annotations

import os
from pathlib import Path

from mcap.writer import Writer

from .mcap_file import McapFile
from .reader import Scan, scan_file
from .schema import PART, STEP_TOPIC, LogError


def recovered_path(src: Path) -> Path:
    """run.mcap.part -> run-recovered.mcap (and run.mcap -> run-recovered.mcap)."""
    name = src.name.removesuffix(PART).removesuffix(".mcap")
    return src.with_name(f"{name}-recovered.mcap")


def _same_file(a: Path, b: Path) -> bool:
    return a.resolve() == b.resolve() or (b.exists() and os.path.samefile(a, b))


def recover(src: str | Path, dst: str | Path | None = None) -> tuple[Path, int]:
    """Write a valid MCAP with every intact message and the metadata of `src` (a file whose writer
    was killed: no footer, maybe a partial last chunk). Returns the new path and the step count."""
    src = Path(src)
    scan = scan_file(src)
    if not scan.header:
        raise LogError(f"{src}: not an MCAP file")
    if not any(m.name == "run" for m in scan.metadata):
        raise LogError(f"{src}: nothing to recover: no `run` metadata record before the damage ({scan.damage})")
    dst = recovered_path(src) if dst is None else Path(dst)
    if _same_file(src, dst) or _same_file(src, _temporary(dst)):
        raise LogError(f"{dst}: recover never overwrites its source")
    steps = len(scan.topic_messages(STEP_TOPIC))
    result = None if any(m.name == "result" for m in scan.metadata) else {
        "status": "recovered", "steps": str(steps), "recovered_from": src.name, "damage": scan.damage or "none"}
    write_copy(scan, dst, result)
    return dst, steps


def _temporary(dst: Path) -> Path:
    return dst.with_name(dst.name + ".recovering")


def write_copy(scan: Scan, dst: Path, result: dict[str, str] | None) -> None:
    """The scanned records (and a `result` record) as a new MCAP, renamed to dst when whole."""
    tmp = _temporary(dst)
    out = McapFile(tmp)
    try:
        _copy(scan, out.writer)
        if result is not None:
            out.writer.add_metadata("result", result)
        out.close()
    except BaseException:
        out.file.close()
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, dst)


def _copy(scan: Scan, w: Writer) -> None:
    for m in scan.metadata:
        w.add_metadata(m.name, m.metadata)
    schema_ids = {s.id: w.register_schema(s.name, s.encoding, s.data) for s in scan.schemas.values()}
    channel_ids = {c.id: w.register_channel(c.topic, c.message_encoding, schema_ids.get(c.schema_id, 0), c.metadata)
                   for c in scan.channels.values()}
    for m in scan.messages:
        if m.channel_id in channel_ids:
            w.add_message(channel_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)


def salvage(part: Path, reason: str) -> None:
    """Keep what `part` holds, the steps up to its last durable flush, as a closed `.part` whose
    `result` record says why it was interrupted."""
    scan = scan_file(part)
    steps = len(scan.topic_messages(STEP_TOPIC))
    write_copy(scan, part, {"status": "interrupted", "reason": reason, "steps": str(steps),
                            "kept": "the steps up to the last flush"})
