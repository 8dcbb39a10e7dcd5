"""``repair``: make a bag left by a crash readable again (MCAP storage). Plain Python; no ROS.

    repair runs/latest/bag            # a bag directory (one .mcap file in it)
    repair some_bag/some_bag_0.mcap   # or the MCAP file itself

Two things can be missing after a crash (``ros2 bag record``, or any tool, killed with SIGKILL,
a power cut, a full disk): ``metadata.yaml`` (rosbag2 writes it on close only) and the end of
the MCAP file (its summary and footer, also written on close; rosbags cannot open an MCAP file
without its footer). ``repair``

1. opens the MCAP file as it is (with rosbags, the reader every tool here uses); if that
   fails, salvages it: reads record after record from the start with the ``mcap`` library's
   stream reader, keeps every schema, channel and message up to the first record that is cut
   off or damaged (a chunk whose CRC or layout does not check out is dropped whole), writes
   them with ``mcap``'s writer to a new, indexed MCAP file in its place and keeps the
   original beside it as ``<name>.mcap.damaged``;
2. writes ``metadata.yaml`` from what the file holds (topics, types, QoS, message counts, time
   range), atomically; a good bag with its ``metadata.yaml`` is left alone unless ``--force``.

Bad input is one ``error:`` line and exit status 2.
"""

from __future__ import annotations

import argparse
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import EndOfFile
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, DataEnd, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import MCAP0_MAGIC, CompressionType, Writer
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import McapReader

from pt326_driver.bag.metadata import METADATA, TopicRecord, metadata_document, write_metadata


class RepairError(ValueError):
    """A bag that cannot be repaired; the message says why."""


@dataclass
class Salvage:
    """What could be read from a damaged MCAP file, in file order (``mcap`` records)."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    stopped_at: int = 0  # byte offset of the first record that could not be read
    reason: str = "end of file"


class _WholeReads:
    """A file whose reads return all the bytes asked for or raise ``EndOfFile``: the
    ``mcap`` stream reader then stops at a record cut off anywhere, instead of taking
    the bytes that are there (and never reads past the end of the file)."""

    def __init__(self, stream, size: int) -> None:
        self._stream, self._size = stream, size
        self.position = 0

    def read(self, n: int) -> bytes:
        if self.position + n > self._size:
            raise EndOfFile(f"a record runs past the end of the file ({self._size} bytes)")
        data = self._stream.read(n)
        self.position += len(data)
        return data


def _records_of(chunk: Chunk) -> list:
    """The records inside a chunk, checked (CRC) and decompressed by ``mcap``."""
    if not chunk.compression and len(chunk.data) != chunk.uncompressed_size:
        raise ValueError("chunk size does not match its data")
    return breakup_chunk(chunk, validate_crc=True)


def salvage(path: Path) -> Salvage:
    """Every whole schema, channel and message of an MCAP file, up to the first damage.

    Read with ``mcap``'s stream reader, record after record from the start, up to the end
    of the data (what follows is the summary, which repeats the schemas and channels). A
    chunk is kept whole or not at all."""
    size = path.stat().st_size
    with open(path, "rb") as raw:
        start = raw.read(len(MCAP0_MAGIC) + 1)
        if start[:-1] != MCAP0_MAGIC or start[-1:] != bytes([Opcode.HEADER]):
            raise RepairError(f"{path} is not an MCAP file (no MCAP magic and header at "
                              "its start)")
        raw.seek(0)
        stream = _WholeReads(raw, size)
        out = Salvage()
        # no size limit: a record longer than the rest of the file is cut off (EndOfFile)
        records = StreamReader(stream, emit_chunks=True, record_size_limit=None).records
        while True:
            out.stopped_at = stream.position
            try:
                record = next(records)
                found = _records_of(record) if isinstance(record, Chunk) else [record]
            except StopIteration:
                return out
            except EndOfFile as exc:  # the last record is cut off: the usual crash
                out.reason = f"record cut off: {exc}" if str(exc) else "record cut off"
                return out
            except Exception as exc:  # whatever the reader trips on: stop before it
                out.reason = (f"damaged record at byte {out.stopped_at}: "
                              f"{type(exc).__name__}: {exc}")
                return out
            if isinstance(record, DataEnd | Footer):
                out.stopped_at = stream.position
                return out
            _keep(found, out)


def _keep(records: list, out: Salvage) -> None:
    """Schemas, channels and the messages of known channels (indexes are rebuilt)."""
    for record in records:
        if isinstance(record, Schema):
            out.schemas[record.id] = record
        elif isinstance(record, Channel):
            out.channels[record.id] = record
        elif isinstance(record, Message) and record.channel_id in out.channels:
            out.messages.append(record)


def rewrite(found: Salvage, target: Path, library: str = "pt326 repair") -> int:
    """``found`` as a new, finished MCAP file at ``target``; the number of messages
    written."""
    with open(target, "xb") as out:
        writer = Writer(out, compression=CompressionType.NONE)
        writer.start(profile="ros2", library=library)
        schema_ids = {sid: writer.register_schema(s.name, s.encoding, s.data)
                      for sid, s in found.schemas.items()}
        schema_ids[0] = 0  # a channel without a schema
        channel_ids = {cid: writer.register_channel(c.topic, c.message_encoding,
                                                    schema_ids[c.schema_id], c.metadata)
                       for cid, c in found.channels.items() if c.schema_id in schema_ids}
        written = 0
        for m in found.messages:
            if m.channel_id in channel_ids:
                writer.add_message(channel_ids[m.channel_id], m.log_time, m.data,
                                   m.publish_time, m.sequence)
                written += 1
        writer.finish()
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
