"""``repair``: make a bag left by a crash readable again (MCAP storage). Plain Python; no ROS.

    repair runs/latest/bag            # a bag directory (one .mcap file in it)
    repair some_bag/some_bag_0.mcap   # or the MCAP file itself

Two things can be missing after a crash (``ros2 bag record``, or any tool, killed with SIGKILL,
a power cut, a full disk): ``metadata.yaml`` (rosbag2 writes it on close only) and the end of
the MCAP file (its summary and footer, also written on close; rosbags cannot open an MCAP file
without its footer). ``repair``

1. opens the MCAP file as it is; if that fails, salvages it: reads record after record from
   the start, keeps every schema, channel and message up to the first record that is cut off
   or damaged (a chunk whose CRC or layout does not check out is dropped whole), writes them
   to a new, indexed MCAP file in its place and keeps the original beside it as
   ``<name>.mcap.damaged``;
2. writes ``metadata.yaml`` from what the file holds (topics, types, QoS, message counts, time
   range), atomically; a good bag with its ``metadata.yaml`` is left alone unless ``--force``.

Bad input is one ``error:`` line and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import struct
import sys
from binascii import crc32
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import DECOMPRESSORS, McapReader

from pt326_driver.bag.durable_mcap import (
    MAGIC,
    OP_CHANNEL,
    OP_CHUNK,
    OP_FOOTER,
    OP_HEADER,
    OP_MESSAGE,
    OP_SCHEMA,
    DurableMcapWriter,
)
from pt326_driver.bag.metadata import METADATA, TopicRecord, metadata_document, write_metadata


class RepairError(ValueError):
    """A bag that cannot be repaired; the message says why."""


@dataclass
class Salvage:
    """What could be read from a damaged MCAP file, in file order."""

    schemas: dict[int, tuple[str, str, bytes]] = field(default_factory=dict)
    channels: dict[int, tuple[int, str, str, bytes]] = field(default_factory=dict)
    messages: list[tuple[int, int, bytes]] = field(default_factory=list)  # (channel, t, data)
    stopped_at: int = 0  # byte offset of the first record that could not be read
    reason: str = "end of file"


def _string(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    if pos + 4 + n > len(buf):
        raise ValueError("string runs past its record")
    return buf[pos + 4:pos + 4 + n].decode(), pos + 4 + n


def _sized(buf: bytes, pos: int) -> tuple[bytes, int]:
    (n,) = struct.unpack_from("<I", buf, pos)
    if pos + 4 + n > len(buf):
        raise ValueError("field runs past its record")
    return buf[pos + 4:pos + 4 + n], pos + 4 + n


def _take(op: int, body: bytes, pending: list) -> None:
    """One schema, channel or message record into ``pending`` (other records: ignored)."""
    if op == OP_SCHEMA:
        (sid,) = struct.unpack_from("<H", body)
        name, pos = _string(body, 2)
        encoding, pos = _string(body, pos)
        data, _ = _sized(body, pos)
        pending.append(("schema", sid, (name, encoding, data)))
    elif op == OP_CHANNEL:
        cid, sid = struct.unpack_from("<HH", body)
        topic, pos = _string(body, 4)
        encoding, pos = _string(body, pos)
        meta, _ = _sized(body, pos)
        pending.append(("channel", cid, (sid, topic, encoding, meta)))
    elif op == OP_MESSAGE:
        cid, _seq, log_time, _pub = struct.unpack_from("<HIQQ", body)
        pending.append(("message", cid, (log_time, bytes(body[22:]))))


def _records(buf: bytes, pos: int, end: int):
    """(op, body, offset) of each whole record in ``buf[pos:end]``; ValueError if cut."""
    while pos < end:
        if pos + 9 > end:
            raise ValueError("record header cut off")
        op, length = struct.unpack_from("<BQ", buf, pos)
        if pos + 9 + length > end:
            raise ValueError(f"record 0x{op:02x} cut off")
        yield op, buf[pos + 9:pos + 9 + length], pos
        pos += 9 + length


def _chunk_records(body: bytes) -> bytes:
    """The records inside a chunk, checked (size, CRC) and decompressed."""
    _start, _end, size, crc = struct.unpack_from("<QQQI", body)
    compression, pos = _string(body, 28)
    (length,) = struct.unpack_from("<Q", body, pos)
    data = body[pos + 8:pos + 8 + length]
    if len(data) != length or compression not in DECOMPRESSORS:
        raise ValueError("chunk cut off or compressed with an unknown method")
    raw = DECOMPRESSORS[compression](bytes(data), size)
    if len(raw) != size or (crc and crc32(raw) != crc):
        raise ValueError("chunk fails its size or CRC check")
    return raw


def salvage(path: Path) -> Salvage:
    """Every whole schema, channel and message of an MCAP file, up to the first damage."""
    buf = path.read_bytes()
    if not buf.startswith(MAGIC) or len(buf) < 9 + len(MAGIC) or buf[8] != OP_HEADER:
        raise RepairError(f"{path} is not an MCAP file (no MCAP magic and header at its start)")
    out = Salvage()
    try:
        for op, body, offset in _records(buf, len(MAGIC), len(buf)):
            out.stopped_at = offset
            if op == OP_FOOTER:
                break
            pending: list = []
            try:
                if op == OP_CHUNK:
                    raw = _chunk_records(body)
                    for inner, inner_body, _ in _records(raw, 0, len(raw)):
                        _take(inner, inner_body, pending)
                else:
                    _take(op, body, pending)
            except (ValueError, struct.error, UnicodeDecodeError, KeyError) as exc:
                out.reason = f"damaged record 0x{op:02x} at byte {offset}: {exc}"
                return out
            _keep(pending, out)
        else:
            out.stopped_at = len(buf)
    except ValueError as exc:  # the last record is cut off: the usual crash
        out.reason = str(exc)
    return out


def _keep(pending: list, out: Salvage) -> None:
    for kind, key, value in pending:
        if kind == "schema":
            out.schemas[key] = value
        elif kind == "channel":
            out.channels[key] = value
        elif key in out.channels:
            out.messages.append((key, *value))


def _meta_dict(meta: bytes) -> dict[str, str]:
    out, pos = {}, 0
    while pos < len(meta):
        key, pos = _string(meta, pos)
        out[key], pos = _string(meta, pos)
    return out


def rewrite(found: Salvage, target: Path) -> int:
    """``found`` as a new MCAP file at ``target``; the number of messages written."""
    writer = DurableMcapWriter(target, library="pt326 repair")
    schema_ids = {sid: writer.add_schema(name, encoding, data.decode())
                  for sid, (name, encoding, data) in found.schemas.items()}
    channel_ids = {}
    for cid, (sid, topic, encoding, meta) in found.channels.items():
        if sid in schema_ids or sid == 0:
            channel_ids[cid] = writer.add_channel(schema_ids.get(sid, 0), topic, encoding,
                                                  _meta_dict(meta))
    written = 0
    for cid, log_time, data in found.messages:
        if cid in channel_ids:
            writer.write(channel_ids[cid], log_time, data)
            written += 1
    writer.close()
    return written


def readable(path: Path) -> str | None:
    """None if rosbags opens the MCAP file as it is, else why not."""
    reader = McapReader(path)
    try:
        reader.open()
    except Exception as exc:  # whatever the reader trips on, the answer is: salvage it
        return f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    reader.close()
    return None


def metadata_from(path: Path) -> dict:
    """``metadata.yaml``'s document for the MCAP file ``path`` (which rosbags can open)."""
    reader = McapReader(path)
    reader.open()
    try:
        topics = [TopicRecord(c.topic, c.msgtype, c.msgcount, "",
                              c.ext.serialization_format,
                              tuple(dump_qos_v9(c.ext.offered_qos_profiles)))
                  for c in reader.connections]
        meta = reader.metadata
        count = meta.message_count
        start, end = (meta.start_time, meta.end_time - 1) if count else (0, 0)
    finally:
        reader.close()
    return metadata_document(path.name, "mcap", topics, start, end)


def _locate(target: Path) -> tuple[Path, Path]:
    """(bag directory, its MCAP file) from a directory or a file."""
    if target.is_file():
        if target.suffix != ".mcap":
            raise RepairError(f"{target}: not an .mcap file (sqlite3 bags are not repaired)")
        return target.parent, target
    if not target.is_dir():
        raise RepairError(f"{target} does not exist")
    files = sorted(target.glob("*.mcap"))
    if len(files) != 1:
        found = ", ".join(f.name for f in files) or "none"
        raise RepairError(f"{target}: expected one .mcap file in the bag, found {found}")
    return target, files[0]


def repair(target: Path, force: bool = False, say=print) -> Path:
    """Make the bag at ``target`` readable; returns its directory."""
    bag, mcap = _locate(target)
    problem = readable(mcap)
    if problem is None and (bag / METADATA).exists() and not force:
        say(f"{bag}: the bag opens as it is (use --force to rewrite {METADATA})")
        return bag
    if problem is not None:
        found = salvage(mcap)
        tmp = mcap.with_name(mcap.name + ".repaired")
        tmp.unlink(missing_ok=True)
        written = rewrite(found, tmp)
        damaged = mcap.with_name(mcap.name + ".damaged")
        os.replace(mcap, damaged)
        os.replace(tmp, mcap)
        say(f"{mcap.name}: {problem.rstrip('.')}; salvaged {written} messages on "
            f"{len(found.channels)} channels (stopped at byte {found.stopped_at}: "
            f"{found.reason}); the original is kept as {damaged.name}")
    document = metadata_from(mcap)
    write_metadata(bag, document)
    info = document["rosbag2_bagfile_information"]
    say(f"{bag / METADATA}: {info['message_count']} messages on "
        f"{len(info['topics_with_message_count'])} topics, "
        f"{info['duration']['nanoseconds'] * 1e-9:.3f} s")
    return bag


def main(argv=None) -> int:
    p = argparse.ArgumentParser(
        prog="repair", description="Make a rosbag2 MCAP bag left by a crash readable: "
        "salvage a cut-off MCAP file, rebuild metadata.yaml.")
    p.add_argument("bag", help="a bag directory (with one .mcap file) or an .mcap file")
    p.add_argument("--force", action="store_true",
                   help=f"rewrite {METADATA} even if the bag opens")
    args = p.parse_args(argv)
    try:
        repair(Path(args.bag), args.force)
    except (RepairError, OSError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
