"""Writing rosbag2 bags (Jazzy layout, metadata version 9) with MCAP storage, without ROS.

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

import math
import os
import re
import shutil
from pathlib import Path
from typing import NamedTuple

from mcap import writer as _mcap_writer
from mcap.records import Header
from mcap.stream_reader import StreamReader

from .definitions import MsgDefinition, get_definition
from .errors import BagError, checked_integer
from .metadata_yaml import STORAGE_IDENTIFIER, load_metadata, yaml_dump
from .qos import qos_profiles
from .signals import hold_while_open, interrupt_safe

__all__ = ["LIBRARY", "BagWriter", "overwrite_refusal"]

#: MCAP header ``library`` string: fixed, so that files do not change with library versions.
LIBRARY = "delay_vicsek_ros msg_tools"
PROFILE = "ros2"
METADATA_VERSION = 9
ROS_DISTRO = "jazzy"
_MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel, sequence, 2 stamps
_UINT64_MAX = 2**64 - 1
_TOPIC_RE = re.compile(r"^(/[A-Za-z_][A-Za-z0-9_]*)+$")


class _Topic(NamedTuple):
    name: str
    msgtype: str
    channel_id: int
    definition: MsgDefinition
    qos: list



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
    stamp = checked_integer(value, what, BagError,
                            "an integer number of nanoseconds (sim time)")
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
