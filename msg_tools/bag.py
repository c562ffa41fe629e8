"""rosbag2 bags (Jazzy layout, metadata version 9) with MCAP storage, without ROS.

Written on the ``mcap`` library so that the project controls chunking and stamps: every message
has ``log_time = publish_time = stamp_ns``, the sim time the caller passes, and nothing in a bag
depends on the wall clock, the host or the library versions, so writing the same messages twice
gives byte-identical files.

Layout, as ``ros2 bag record -s mcap`` writes it::

    NAME/                      the bag directory
        NAME_0.mcap            profile "ros2"; one schema ("ros2msg" text) per type; one
                               channel per topic ("cdr", metadata offered_qos_profiles and
                               topic_type_hash); chunked messages; a "rosbag2" metadata record
                               (serialized_metadata); summary section with statistics and indexes
        metadata.yaml          rosbag2_bagfile_information, version 9

Interrupt safety: SIGINT/SIGTERM arriving while the writer writes (a message, a chunk, the
summary, metadata.yaml) are held until that write is complete and then delivered to the handler
that was installed (:mod:`msg_tools.signals`), so a Ctrl-C never leaves a half-written chunk or
a summary that counts more than the file holds.

Crash safety: each finished chunk is handed to the OS at once (``flush``), and metadata.yaml is
written last. A writer that is killed leaves ``NAME_0.mcap`` without summary/footer and no
metadata.yaml; ``BagReader(path, recover=True)`` reads it up to its last complete chunk. A writer
that fails in Python (exception inside ``with``, or :meth:`BagWriter.abort`) removes the bag.
"""

from __future__ import annotations

import heapq
import math
import operator
import os
import re
import shutil
import struct
from collections import Counter
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import numpy as np
import yaml
from mcap import writer as _mcap_writer
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Header, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from .cdr import decode_pose_array
from .definitions import POSE_ARRAY, MsgDefinition, get_definition
from .errors import BagError, MsgError
from .metadata_yaml import STORAGE_IDENTIFIER, load_metadata, yaml_dump
from .qos import qos_profiles
from .signals import hold_while_open, interrupt_safe

__all__ = [
    "LIBRARY",
    "BagMessage",
    "RecoveryInfo",
    "PoseSeries",
    "BagWriter",
    "BagReader",
    "read_pose_frames",
]

#: MCAP header ``library`` string: fixed, so that files do not change with library versions.
LIBRARY = "delay_vicsek_ros msg_tools"
PROFILE = "ros2"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
_MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, 2 stamps
_UINT64_MAX = 2**64 - 1
_TOPIC_RE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")

# ---------------------------------------------------------------------------------------------
# records


class BagMessage(NamedTuple):
    """One message of a bag: ``data`` is its serialized CDR (``bytes``)."""

    topic: str
    msgtype: str
    log_time_ns: int
    data: bytes


class RecoveryInfo(NamedTuple):
    """What a recovery read found in a bag whose writer did not finish."""

    complete: bool  # every file ended with a footer (the writer had finished)
    messages: int  # messages read, from complete chunks
    bytes_read: int  # bytes up to the end of the last complete record, all files
    bytes_total: int  # file sizes, all files
    error: str  # why reading stopped before the footer ("" if complete)


class PoseSeries(NamedTuple):
    """A PoseArray topic as arrays: stamps_ns (T,) int64 header stamps; positions and
    headings (T, N, 2) float64. ``steps = stamps_ns // time_step_ns``."""

    stamps_ns: np.ndarray
    positions: np.ndarray
    headings: np.ndarray


class _Topic(NamedTuple):
    name: str
    msgtype: str
    channel_id: int
    definition: MsgDefinition
    qos: list


# ---------------------------------------------------------------------------------------------
# writer

_COMPRESSION = {
    "none": _mcap_writer.CompressionType.NONE,
    "zstd": _mcap_writer.CompressionType.ZSTD,
    "lz4": _mcap_writer.CompressionType.LZ4,
}


def _mcap_library(file: Path) -> str | None:
    """The ``library`` string of an MCAP file's header record (None if it has none)."""
    try:
        with open(file, "rb") as stream:
            for record in StreamReader(stream, skip_magic=False).records:
                return record.library if isinstance(record, Header) else None
    except Exception:  # noqa: BLE001 - anything unreadable is not recognisably ours
        return None
    return None


def _not_our_bag(path: Path, library: str) -> str:
    """Why the directory ``path`` is not recognisably a bag written by this module ("" if it
    is, or if it is empty): its metadata.yaml must be a rosbag2 one, every other entry a file it
    lists, and each listed MCAP file's header must name this library (``LIBRARY``)."""
    entries = list(path.iterdir())
    if not entries:
        return ""
    meta = path / "metadata.yaml"
    if not meta.is_file():
        return f"it has no metadata.yaml; it holds {sorted(p.name for p in entries)[:5]}"
    try:
        info = load_metadata(meta)
    except BagError as exc:
        return f"its metadata.yaml is not a rosbag2 one: {exc}"
    listed = info["relative_file_paths"]
    if not isinstance(listed, list) or not all(isinstance(p, str) for p in listed):
        return "its metadata.yaml has no list of relative_file_paths"
    names = {Path(p).name for p in listed}
    foreign = sorted(p.name for p in entries if not p.is_file() or p.name not in
                     names | {"metadata.yaml", "metadata.yaml.tmp"})
    if foreign:
        return f"it holds entries its metadata.yaml does not list: {foreign[:5]}"
    for name in sorted(names):
        file = path / name
        if file.is_file() and _mcap_library(file) not in (library, LIBRARY):
            return f"'{name}' was not written by {LIBRARY!r}"
    return ""


def overwrite_refusal(path: str | os.PathLike, library: str = LIBRARY) -> str:
    """Why ``BagWriter(path, overwrite=True)`` would refuse to replace the existing ``path``
    (one sentence), or "" if it would replace it (or ``path`` does not exist)."""
    path = Path(path)
    if not (path.exists() or path.is_symlink()):
        return ""
    if path.is_symlink() or not path.is_dir():
        return f"cannot overwrite '{path}': it is not a directory"
    why = _not_our_bag(path, library)
    if why:
        return (f"refusing to overwrite '{path}': it is not a bag directory written by "
                f"msg_tools ({why}); remove it by hand")
    return ""


def _stamp(value: object, what: str) -> int:
    if isinstance(value, (bool, np.bool_)):
        raise BagError(f"{what} must be an integer number of nanoseconds, got bool {value!r}")
    try:
        stamp = operator.index(value)
    except TypeError:
        raise BagError(f"{what} must be an integer number of nanoseconds (sim time), got "
                       f"{type(value).__name__} {value!r}") from None
    if not 0 <= stamp <= _UINT64_MAX:
        raise BagError(f"{what}={stamp} is outside the MCAP timestamp range [0, 2**64 - 1]")
    return stamp


class BagWriter:
    """Write a rosbag2 (Jazzy, MCAP) bag directory.

    path: the bag directory to create; the MCAP file is ``path/<name>_0.mcap``.
    overwrite: replace an existing bag directory (the CLI's ``--force``). Without it an existing
        path is an error. Only a directory holding nothing but bag files is ever deleted.
    chunk_size: uncompressed bytes of messages per MCAP chunk (>= 1). A chunk is written and
        flushed to the OS as soon as it is full, so a killed writer loses at most one chunk.
    compression: chunk compression, 'none' (rosbag2's default), 'zstd' or 'lz4'.
    flush_every_s: also end a chunk once it spans this much *sim* time (log time), e.g. so a
        slow live recorder loses at most that much. Sim time, never wall time, so chunk
        boundaries and bytes stay deterministic. None (default): by size only.
    library: the MCAP header's library string (fixed by default; never a version or a date).

    Use as a context manager: a normal exit closes the bag (summary, metadata.yaml); an
    exception removes the bag. Call sequence: add_topic(...), write(...)*, close().
    """

    @interrupt_safe
    def __init__(self, path: str | os.PathLike, *, overwrite: bool = False,
                 chunk_size: int = 1024 * 1024, compression: str = "none",
                 flush_every_s: float | None = None, library: str = LIBRARY):
        self.path = Path(path)
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise BagError(f"chunk_size must be an integer >= 1 (bytes), got {chunk_size!r}")
        if compression not in _COMPRESSION:
            raise BagError(f"compression must be one of {sorted(_COMPRESSION)}, got "
                           f"{compression!r}")
        if compression == "zstd" and _mcap_writer.zstandard is None:
            raise BagError("compression='zstd' needs the 'zstandard' package (pip install "
                           "zstandard); use compression='none'")
        if compression == "lz4" and _mcap_writer.lz4 is None:
            raise BagError("compression='lz4' needs the 'lz4' package; use compression='none'")
        if flush_every_s is not None:
            if (isinstance(flush_every_s, bool) or not isinstance(flush_every_s, (int, float))
                    or not math.isfinite(flush_every_s) or flush_every_s <= 0):
                raise BagError(f"flush_every_s must be a finite number > 0 (sim seconds) or "
                               f"None, got {flush_every_s!r}")
        if not isinstance(library, str):
            raise BagError(f"library must be a str, got {library!r}")
        self._chunk_size = chunk_size
        self._library = library
        self._flush_every_ns = (None if flush_every_s is None
                                else max(1, int(round(flush_every_s * 1e9))))
        self._compression = compression

        self._prepare_directory(overwrite)
        self._created = True
        self._signals = hold_while_open()    # writes then hold SIGINT/SIGTERM cheaply
        self._signals.acquire()
        self.mcap_path = self.path / f"{self.path.name}_0.mcap"
        try:
            self._file = open(self.mcap_path, "xb")
            self._writer = _mcap_writer.Writer(
                self._file,
                chunk_size=2**62,  # never chunk on its own: we decide, then flush to the OS
                compression=_COMPRESSION[compression],
            )
            self._writer.start(profile=PROFILE, library=library)
            self._file.flush()
        except BaseException:
            self._signals.release()
            self._remove()
            raise
        self._topics: dict[str, _Topic] = {}
        self._schemas: dict[str, int] = {}
        self._counts: dict[str, int] = {}
        self._custom_data: dict[str, str] = {}
        self._min_ns: int | None = None
        self._max_ns: int | None = None
        self._chunk_bytes = 0
        self._chunk_first_ns: int | None = None
        self._open = True

    # -- set-up ----------------------------------------------------------------------------

    def _prepare_directory(self, overwrite: bool) -> None:
        path = self.path
        if path.exists() or path.is_symlink():
            if not overwrite:
                raise BagError(f"bag directory '{path}' already exists; choose another path or "
                               f"use --force (overwrite=True) to replace it")
            why = overwrite_refusal(path, self._library)
            if why:
                raise BagError(why)
            shutil.rmtree(path)
        try:
            path.mkdir(parents=True)
        except OSError as exc:
            raise BagError(f"cannot create bag directory '{path}': {exc}") from None

    def _check_open(self) -> None:
        if not self._open:
            raise BagError(f"the writer of '{self.path}' is closed")

    @interrupt_safe
    def add_topic(self, name: str, msgtype: str, qos: object = "reliable_volatile", *,
                  definition: str | None = None, type_hash: str | None = None) -> None:
        """Register topic ``name`` of type ``msgtype`` ("pkg/msg/Type").

        qos: offered QoS recorded for the topic: a preset name from QOS_PRESETS
            ('reliable_volatile', 'transient_local', 'best_effort'), a dict overriding some of
            the keys history, depth, reliability, durability, deadline, lifespan, liveliness,
            liveliness_lease_duration, avoid_ros_namespace_conventions, or a list of those (one
            profile per publisher).
        definition, type_hash: ros2msg text and RIHS01 hash, needed only for a type that is
            neither in MSG_DEFINITIONS nor a standard ROS 2 Jazzy message known to rosbags.
        """
        self._check_open()
        if not isinstance(name, str) or not _TOPIC_RE.match(name):
            raise BagError(f"topic name must be an absolute ROS name like '/flock/poses', got "
                           f"{name!r}")
        if name in self._topics:
            raise BagError(f"topic {name!r} was already added (as {self._topics[name].msgtype})")
        if not isinstance(msgtype, str) or msgtype.count("/") != 2:
            raise BagError(f"msgtype must look like 'pkg/msg/Type', got {msgtype!r}")
        profiles = qos_profiles(qos)
        if definition is not None or type_hash is not None:
            if not (isinstance(definition, str) and isinstance(type_hash, str)
                    and re.fullmatch(r"RIHS01_[0-9a-f]{64}", type_hash)):
                raise BagError(f"definition (str) and type_hash ('RIHS01_' + 64 hex digits) must "
                               f"be given together, got {definition!r:.40}, {type_hash!r}")
            msgdef = MsgDefinition(msgtype, definition, type_hash)
        else:
            msgdef = get_definition(msgtype)
            if msgdef is None:
                raise BagError(f"unknown message type {msgtype!r}: not in MSG_DEFINITIONS nor in "
                               f"the ROS 2 Jazzy typestore; pass definition= and type_hash=")
        schema_id = self._schemas.get(msgtype)
        if schema_id is None:
            schema_id = self._writer.register_schema(
                name=msgtype, encoding=msgdef.encoding, data=msgdef.text.encode("utf-8"))
            self._schemas[msgtype] = schema_id
        channel_id = self._writer.register_channel(
            topic=name,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata={"offered_qos_profiles": yaml_dump(profiles),
                      "topic_type_hash": msgdef.type_hash},
        )
        self._topics[name] = _Topic(name, msgtype, channel_id, msgdef, profiles)
        self._counts[name] = 0

    def set_custom_data(self, key: str, value: str) -> None:
        """Store ``key: value`` (both str) in metadata.yaml's custom_data."""
        self._check_open()
        if not isinstance(key, str) or not key:
            raise BagError(f"custom_data key must be a non-empty str, got {key!r}")
        if not isinstance(value, str):
            raise BagError(f"custom_data[{key!r}] must be a str (convert it yourself, e.g. with "
                           f"json.dumps), got {type(value).__name__} {value!r}")
        self._custom_data[key] = value

    # -- writing ---------------------------------------------------------------------------

    @interrupt_safe
    def write(self, topic: str, stamp_ns: int, data: bytes | bytearray | memoryview) -> None:
        """Append one CDR message; log_time = publish_time = ``stamp_ns`` (integer sim time)."""
        self._check_open()
        entry = self._topics.get(topic)
        if entry is None:
            raise BagError(f"topic {topic!r} was not added; add_topic() it first (known: "
                           f"{sorted(self._topics)})")
        stamp = _stamp(stamp_ns, "stamp_ns")
        if not isinstance(data, bytes):
            try:
                data = bytes(memoryview(data))
            except TypeError:
                raise BagError(f"data must be bytes-like CDR, got {type(data).__name__}") from None
        sequence = self._counts[topic]
        self._writer.add_message(channel_id=entry.channel_id, log_time=stamp, data=data,
                                 publish_time=stamp, sequence=sequence & 0xFFFFFFFF)
        self._counts[topic] = sequence + 1
        if self._min_ns is None:
            self._min_ns = self._max_ns = stamp
        else:
            self._min_ns = min(self._min_ns, stamp)
            self._max_ns = max(self._max_ns, stamp)
        if self._chunk_first_ns is None:
            self._chunk_first_ns = stamp
        self._chunk_bytes += len(data) + _MESSAGE_RECORD_OVERHEAD
        if self._chunk_bytes >= self._chunk_size or (
                self._flush_every_ns is not None
                and stamp - self._chunk_first_ns >= self._flush_every_ns):
            self.flush()

    @interrupt_safe
    def flush(self) -> None:
        """End the current chunk (if it has messages) and hand everything to the OS. A failing
        write (full disk, file size limit, I/O error) raises BagError; see
        :meth:`close_incomplete`."""
        self._check_open()
        try:
            self._writer.flush()
            self._file.flush()
        except OSError as exc:
            raise self._io_failed(exc, "writing a chunk") from None
        self._chunk_bytes = 0
        self._chunk_first_ns = None
        self._flushed_counts = dict(self._counts)

    # -- write errors ------------------------------------------------------------------------

    def _io_failed(self, exc: OSError, what: str) -> BagError:
        """The package error for an OSError while writing; the writer is then 'failed'."""
        self._failed = True
        self.failure = f"{what}: {exc.strerror or exc}"
        return BagError(f"cannot write bag '{self.path}' ({what}): "
                        f"{exc.strerror or exc}; what was flushed before stays readable with "
                        "BagReader(path, recover=True)")

    @property
    def failed(self) -> bool:
        """True after a write error (only :meth:`close_incomplete` is useful then; the error is
        in :attr:`failure`, e.g. "writing a chunk: No space left on device")."""
        return getattr(self, "_failed", False)

    def close_incomplete(self) -> dict[str, int]:
        """End a writer after a write error without finishing the MCAP file (no summary): close
        the file as it is and write metadata.yaml (if the disk allows) counting the messages of
        the chunks flushed before the error — what ``BagReader(path, recover=True)`` returns.
        Returns those counts. Never raises for I/O errors."""
        counts = dict(getattr(self, "_flushed_counts", {}))
        if not self._open:
            return counts
        self._open = False
        self._signals.release()
        try:
            self._file.close()
        except OSError:
            pass
        saved, self._counts = self._counts, {t: counts.get(t, 0) for t in self._counts}
        try:
            text = yaml_dump({"rosbag2_bagfile_information": self._metadata()}) + "\n"
            tmp = self.path / "metadata.yaml.tmp"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.path / "metadata.yaml")
        except OSError:
            pass
        finally:
            self._counts = saved
        return counts

    # -- metadata --------------------------------------------------------------------------

    @property
    def message_counts(self) -> dict[str, int]:
        return dict(self._counts)

    def _metadata(self) -> dict:
        start = self._min_ns or 0
        duration = 0 if self._min_ns is None else self._max_ns - self._min_ns
        total = sum(self._counts.values())
        file_name = self.mcap_path.name
        return {
            "version": METADATA_VERSION,
            "storage_identifier": STORAGE_IDENTIFIER,
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": total,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": t.name,
                        "type": t.msgtype,
                        "serialization_format": "cdr",
                        "offered_qos_profiles": t.qos,
                        "type_description_hash": t.definition.type_hash,
                    },
                    "message_count": self._counts[t.name],
                }
                for t in self._topics.values()
            ],
            "compression_format": "",  # MCAP chunk compression is storage-internal in rosbag2
            "compression_mode": "",
            "relative_file_paths": [file_name],
            "files": [{
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }],
            "custom_data": dict(self._custom_data) or None,
            "ros_distro": ROS_DISTRO,
        }

    # -- ending ----------------------------------------------------------------------------

    @interrupt_safe
    def close(self) -> None:
        """Finish the MCAP file (rosbag2 metadata record, summary, footer), then write
        metadata.yaml. Closing twice is a no-op."""
        if not self._open:
            return
        metadata = self._metadata()
        try:
            self._writer.flush()
            self._file.flush()
        except OSError as exc:
            raise self._io_failed(exc, "writing the last chunk") from None
        self._flushed_counts = dict(self._counts)
        try:
            self._writer.add_metadata("rosbag2", {"serialized_metadata": yaml_dump(metadata)})
            self._writer.finish()
            self._file.close()
            self._open = False
            text = yaml_dump({"rosbag2_bagfile_information": metadata}) + "\n"
            tmp = self.path / "metadata.yaml.tmp"
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, self.path / "metadata.yaml")
        except OSError as exc:
            raise self._io_failed(exc, "writing the summary and metadata.yaml") from None
        self._signals.release()

    @interrupt_safe
    def abort(self) -> None:
        """Stop without finishing and delete the bag directory this writer created."""
        if self._open:
            self._open = False
            self._signals.release()
            try:
                self._file.close()
            finally:
                self._remove()

    def _remove(self) -> None:
        if getattr(self, "_created", False):
            shutil.rmtree(self.path, ignore_errors=True)
            self._created = False

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()

    def __repr__(self) -> str:
        state = "open" if self._open else "closed"
        return f"BagWriter('{self.path}', {state}, {sum(self._counts.values())} messages)"


# ---------------------------------------------------------------------------------------------
# reader


def _describe_chunk(reader, chunk) -> str:
    """'chunk k of M (log times a..b ns)' for a chunk record of ``reader``'s file."""
    times = (getattr(chunk, "message_start_time", None), getattr(chunk, "message_end_time", None))
    indexes = reader.get_summary().chunk_indexes
    for k, index in enumerate(indexes):
        if (index.message_start_time, index.message_end_time) == times:
            return (f"chunk {k + 1} of {len(indexes)} (offset {index.chunk_start_offset}, log "
                    f"times {times[0]}..{times[1]} ns)")
    return f"a chunk (log times {times[0]}..{times[1]} ns)"


class BagReader:
    """Read a rosbag2 MCAP bag (directory, or a single ``.mcap`` file).

    recover=False: the bag must be complete (metadata.yaml and an MCAP summary); a bag whose
        writer was killed raises BagError saying to use recover=True. Every chunk's CRC is
        verified as it is read: a damaged chunk is a BagError naming it.
    recover=True: read each MCAP file front to back, ignoring metadata.yaml and the summary, up
        to its last complete chunk (a truncated tail is dropped; see :attr:`recovery`). Messages
        are held in memory to sort them by log time.
    """

    def __init__(self, path: str | os.PathLike, *, recover: bool = False):
        self.path = Path(path)
        self.recovered = bool(recover)
        self.metadata: dict | None = None
        self.recovery: RecoveryInfo | None = None
        meta_path = None
        if self.path.is_dir():
            meta_path = self.path / "metadata.yaml"
            if meta_path.is_file():
                try:
                    self.metadata = load_metadata(meta_path)
                except BagError:
                    if not recover:
                        raise
            elif not recover:
                raise BagError(f"bag '{self.path}' has no metadata.yaml (was its writer killed?); "
                               f"open it with BagReader(path, recover=True) to read it up to its "
                               f"last complete chunk")
        elif not (self.path.is_file() and self.path.suffix == ".mcap"):
            raise BagError(f"no bag at '{self.path}': expected a bag directory or a .mcap file")

        if self.metadata is not None and not recover:
            self.files = [self.path / Path(p).name for p in self.metadata["relative_file_paths"]]
            missing = [str(p) for p in self.files if not p.is_file()]
            if missing:
                raise BagError(f"bag '{self.path}': files listed in metadata.yaml are missing: "
                               f"{missing}")
        elif self.path.is_dir():
            self.files = sorted(self.path.glob("*.mcap"))
            if not self.files:
                raise BagError(f"bag directory '{self.path}' holds no .mcap file")
        else:
            self.files = [self.path]

        self._channels: dict[tuple[int, int], Channel] = {}  # (file index, channel id)
        self._schemas: dict[tuple[int, int], Schema] = {}
        self._counts: Counter = Counter()  # (file index, channel id) -> messages
        self._mcap_custom: dict[str, str] = {}
        if recover:
            self._scan_recover()
        else:
            self._read_summaries()

    # -- opening ---------------------------------------------------------------------------

    def _read_summaries(self) -> None:
        for index, file in enumerate(self.files):
            try:
                with open(file, "rb") as stream:
                    reader = make_reader(stream)
                    summary = reader.get_summary()
                    if summary is None or summary.statistics is None:
                        raise McapError("no summary section")
                    for record in reader.iter_metadata():
                        if record.name == "rosbag2" and "serialized_metadata" in record.metadata:
                            info = yaml.safe_load(record.metadata["serialized_metadata"])
                            if isinstance(info, dict) and isinstance(info.get("custom_data"),
                                                                     dict):
                                self._mcap_custom.update(info["custom_data"])
            except (McapError, OSError, ValueError, EOFError, struct.error) as exc:
                raise BagError(f"'{file}' is not a finished MCAP file ({exc}); was its writer "
                               f"killed? open it with BagReader(path, recover=True) to read it "
                               f"up to its last complete chunk") from None
            for cid, channel in summary.channels.items():
                self._channels[index, cid] = channel
            for sid, schema in summary.schemas.items():
                self._schemas[index, sid] = schema
            for cid, count in summary.statistics.channel_message_counts.items():
                self._counts[index, cid] += count

    def _scan_file(self, index: int, on_message=None) -> tuple[bool, int, str]:
        """Read file ``index`` front to back; returns (footer reached, good bytes, error)."""
        good_end = 0
        footer = False
        with open(self.files[index], "rb") as stream:
            try:
                for record in StreamReader(stream, validate_crcs=True).records:
                    if isinstance(record, Schema):
                        self._schemas[index, record.id] = record
                    elif isinstance(record, Channel):
                        self._channels[index, record.id] = record
                    elif isinstance(record, Message) and on_message is not None:
                        on_message(record)
                    elif isinstance(record, Footer):
                        footer = True
                    good_end = stream.tell()
            except Exception as exc:  # noqa: BLE001 - whatever follows the last good record
                return False, good_end, f"{type(exc).__name__}: {exc}".rstrip(": ")
            if footer:  # the reader stops after the footer and its closing magic
                return True, stream.tell(), ""
        return False, good_end, "end of file before the footer"

    def _scan_recover(self) -> None:
        complete, good, total, errors = True, 0, 0, []
        for index, file in enumerate(self.files):
            done, good_end, error = self._scan_file(
                index, lambda m, i=index: self._counts.update(((i, m.channel_id),)))
            complete &= done
            good += good_end
            total += file.stat().st_size
            if error:
                errors.append(f"{file.name}: {error}")
        self.recovery = RecoveryInfo(complete, sum(self._counts.values()), good, total,
                                     "; ".join(errors))

    # -- queries ---------------------------------------------------------------------------

    def _msgtype(self, key: tuple[int, int]) -> str:
        channel = self._channels[key]
        schema = self._schemas.get((key[0], channel.schema_id))
        return schema.name if schema is not None else ""

    def topics(self) -> dict[str, tuple[str, int]]:
        """``{topic: (msgtype, message count)}`` from the MCAP files (summary statistics, or the
        recovery scan); topics appear in channel order."""
        out: dict[str, tuple[str, int]] = {}
        for key, channel in self._channels.items():
            msgtype, count = out.get(channel.topic, (self._msgtype(key), 0))
            out[channel.topic] = (msgtype, count + self._counts.get(key, 0))
        return out

    @property
    def message_count(self) -> int:
        return sum(self._counts.values())

    @property
    def custom_data(self) -> dict[str, str]:
        """metadata.yaml's custom_data (or the MCAP rosbag2 record's); {} if none."""
        if self.metadata is not None and isinstance(self.metadata.get("custom_data"), dict):
            return {str(k): str(v) for k, v in self.metadata["custom_data"].items()}
        return dict(self._mcap_custom)

    def check_custom_data(self) -> None:
        """metadata.yaml's custom_data must equal the copy in the MCAP file's rosbag2 metadata
        record (both are written from one dict when the bag is closed); BagError naming the
        first key that differs. A bag with only one of the two records passes."""
        if self.metadata is None or not self._mcap_custom:
            return
        meta = self.metadata.get("custom_data")
        meta = {str(k): str(v) for k, v in meta.items()} if isinstance(meta, dict) else {}
        mcap = {str(k): str(v) for k, v in self._mcap_custom.items()}
        for key in sorted(set(meta) | set(mcap)):
            if meta.get(key) != mcap.get(key):
                raise BagError(f"bag '{self.path}': custom_data[{key!r}] in metadata.yaml "
                               f"differs from the copy in the MCAP file "
                               f"('{self.files[0].name}', rosbag2 metadata record): one of the "
                               "two was altered")

    def messages(self, topics: Iterable[str] | str | None = None) -> Iterator[BagMessage]:
        """Messages of ``topics`` (all if None) in log-time order (ties: file order)."""
        wanted = None if topics is None else ({topics} if isinstance(topics, str)
                                              else set(topics))
        if wanted is not None:
            unknown = wanted - set(self.topics())
            if unknown:
                raise BagError(f"topics {sorted(unknown)} are not in bag '{self.path}'; it has "
                               f"{sorted(self.topics())}")
        if self.recovered:
            yield from self._messages_recovered(wanted)
            return
        streams = [self._file_messages(index, wanted) for index in range(len(self.files))]
        if len(streams) == 1:
            yield from streams[0]
        else:
            yield from heapq.merge(*streams, key=lambda m: m.log_time_ns)

    def _file_messages(self, index: int, wanted: set | None) -> Iterator[BagMessage]:
        types = {cid: self._msgtype((i, cid)) for (i, cid) in self._channels if i == index}
        file = self.files[index]
        with open(file, "rb") as stream:
            reader = make_reader(stream, validate_crcs=True)
            messages = reader.iter_messages(topics=None if wanted is None else sorted(wanted),
                                            log_time_order=True)
            while True:
                try:
                    _schema, channel, message = next(messages)
                except StopIteration:
                    return
                except CRCValidationError as exc:
                    raise BagError(f"'{file}': {_describe_chunk(reader, exc.record)} is "
                                   f"damaged: CRC mismatch (stored 0x{exc.expected:08x}, "
                                   f"computed 0x{exc.actual:08x})") from None
                except (McapError, OSError, ValueError, EOFError, KeyError,
                        struct.error) as exc:
                    raise BagError(f"'{file}' is damaged: {type(exc).__name__}: "
                                   f"{exc}".rstrip(": ")) from None
                yield BagMessage(channel.topic, types.get(channel.id, ""), message.log_time,
                                 message.data)

    def _messages_recovered(self, wanted: set | None) -> Iterator[BagMessage]:
        found: list[tuple[int, int, BagMessage]] = []
        for index in range(len(self.files)):
            def keep(message: Message, i: int = index) -> None:
                channel = self._channels.get((i, message.channel_id))
                if channel is None or (wanted is not None and channel.topic not in wanted):
                    return
                found.append((message.log_time, len(found),
                              BagMessage(channel.topic, self._msgtype((i, message.channel_id)),
                                         message.log_time, message.data)))
            self._scan_file(index, keep)
        found.sort(key=lambda item: (item[0], item[1]))
        for _, _, message in found:
            yield message

    def check_counts(self) -> dict[str, int]:
        """Count every message by reading the bag and compare with metadata.yaml (per topic,
        total, per file) and with the MCAP statistics; BagError on any mismatch.
        Returns the counted ``{topic: count}``."""
        if self.metadata is None:
            raise BagError(f"bag '{self.path}' has no metadata.yaml to check the counts against")
        counted = Counter(m.topic for m in self.messages())
        problems = []
        recorded = {}
        for entry in self.metadata["topics_with_message_count"]:
            name = entry["topic_metadata"]["name"]
            recorded[name] = recorded.get(name, 0) + int(entry["message_count"])
        for name in sorted(set(recorded) | set(counted)):
            if recorded.get(name, 0) != counted.get(name, 0):
                problems.append(f"{name}: metadata.yaml says {recorded.get(name, 0)}, the bag "
                                f"holds {counted.get(name, 0)}")
        total = sum(counted.values())
        if int(self.metadata["message_count"]) != total:
            problems.append(f"message_count: metadata.yaml says "
                            f"{self.metadata['message_count']}, the bag holds {total}")
        files = self.metadata.get("files") or []
        if files and sum(int(f.get("message_count", 0)) for f in files) != total:
            problems.append(f"files[].message_count add up to "
                            f"{sum(int(f.get('message_count', 0)) for f in files)}, the bag "
                            f"holds {total}")
        for name, (_, count) in self.topics().items():
            if count != counted.get(name, 0):
                problems.append(f"{name}: MCAP statistics say {count}, the bag holds "
                                f"{counted.get(name, 0)}")
        if problems:
            raise BagError(f"message counts of bag '{self.path}' do not match: "
                           + "; ".join(problems))
        return dict(counted)

    def __enter__(self) -> "BagReader":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        return None

    def __repr__(self) -> str:
        mode = ", recover=True" if self.recovered else ""
        return f"BagReader('{self.path}'{mode}, {self.message_count} messages)"


# ---------------------------------------------------------------------------------------------
# convenience


def read_pose_frames(path: str | os.PathLike, topic: str = "/flock/poses", *,
                     recover: bool = False) -> PoseSeries:
    """All PoseArray frames of ``topic`` as arrays, in log-time order.

    Returns PoseSeries(stamps_ns (T,) int64 from the message headers, positions (T, N, 2),
    headings (T, N, 2)); every frame must have the same N. An empty topic gives T = N = 0.
    """
    reader = BagReader(path, recover=recover)
    topics = reader.topics()
    if topic not in topics:
        raise BagError(f"topic {topic!r} is not in bag '{path}'; it has {sorted(topics)}")
    msgtype, count = topics[topic]
    if msgtype != POSE_ARRAY:
        raise BagError(f"topic {topic!r} in bag '{path}' has type {msgtype}, not {POSE_ARRAY}")
    stamps = np.empty(count, dtype=np.int64)
    positions = headings = None
    t = 0
    for message in reader.messages(topic):
        try:
            frame = decode_pose_array(message.data)
        except MsgError as exc:
            raise BagError(f"bag '{path}', {topic} message {t} (log time "
                           f"{message.log_time_ns} ns): {exc}") from None
        n = frame.positions.shape[0]
        if positions is None:
            positions = np.empty((count, n, 2), dtype=np.float64)
            headings = np.empty((count, n, 2), dtype=np.float64)
        elif n != positions.shape[1]:
            raise BagError(f"bag '{path}', {topic} message {t} (stamp {frame.stamp_ns} ns) has "
                           f"{n} poses, but the first frame has {positions.shape[1]}")
        if t >= count:  # cannot happen with a consistent bag
            raise BagError(f"bag '{path}' holds more {topic} messages than its index says "
                           f"({count}); check it with BagReader.check_counts()")
        stamps[t] = frame.stamp_ns
        positions[t] = frame.positions
        headings[t] = frame.headings
        t += 1
    if positions is None:
        return PoseSeries(np.empty(0, dtype=np.int64), np.empty((0, 0, 2)), np.empty((0, 0, 2)))
    return PoseSeries(stamps[:t], positions[:t], headings[:t])

