"""A rosbag2 bag's ``metadata.yaml``, as plain Python (no ROS): made, and written atomically.

The same document rosbags' writer makes on close (rosbag2 metadata version 9, as Jazzy
writes it), for a bag of one storage file. The recorder writes it when the bag opens and
again after every flush; ``repair`` writes it from what an MCAP file holds. It is written to
a temporary file in the bag and moved over the old one (``os.replace``), so a reader, or a
process killed at any moment, sees the old document or the new one, never half of one.
Dumped by PyYAML's libyaml dumper (about 1 ms; ruamel's pure-Python one took 30 ms, held
under the bag's lock at every flush), keys sorted, as rosbags writes it.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

METADATA = "metadata.yaml"


@dataclass(frozen=True)
class TopicRecord:
    """One topic of the bag and how many of its messages the storage file holds."""

    name: str
    msgtype: str
    count: int
    type_hash: str = ""  # RIHS01 type description hash, "" if unknown
    serialization_format: str = "cdr"
    qos: tuple = ()  # offered QoS profiles, as metadata version 9 lists them


def metadata_document(file_name: str, storage: str, topics: list[TopicRecord],
                      start_ns: int, end_ns: int, version: int = 9) -> dict:
    """The ``rosbag2_bagfile_information`` document (start/end: first and last message)."""
    count = sum(t.count for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        "version": version,
        "storage_identifier": storage,
        "relative_file_paths": [file_name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.msgtype,
                                "serialization_format": t.serialization_format,
                                "offered_qos_profiles": list(t.qos),
                                "type_description_hash": t.type_hash},
             "message_count": t.count}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": None,
        "ros_distro": "jazzy",
    }
    return {"rosbag2_bagfile_information": info}


def write_metadata(bag: str | Path, document: dict, fsync: bool = False) -> Path:
    """``bag/metadata.yaml`` replaced atomically by ``document``."""
    text = yaml.dump(document, Dumper=getattr(yaml, "CSafeDumper", yaml.SafeDumper),
                     default_flow_style=False, sort_keys=True)
    path = Path(bag) / METADATA
    tmp = path.with_name(METADATA + ".tmp")
    with open(tmp, "w", encoding="utf-8") as out:
        out.write(text)
        if fsync:
            out.flush()
            os.fsync(out.fileno())
    os.replace(tmp, path)
    return path
