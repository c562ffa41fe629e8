"""Reading rosbag2 bags (Jazzy, MCAP storage) without ROS: a bag directory or one ``.mcap`` file.

A finished bag is read through its metadata.yaml and each MCAP file's summary; every chunk's CRC
is verified as it is read, so a damaged chunk is a BagError naming it. A bag whose writer was
killed (no summary, no metadata.yaml) is read with ``BagReader(path, recover=True)`` up to its
last complete chunk, and :class:`RecoveryInfo` says what was found. :func:`read_pose_frames`
gives a PoseArray topic as arrays.
"""

from __future__ import annotations

import heapq
import os
import struct
from collections import Counter
from pathlib import Path
from typing import Iterable, Iterator, NamedTuple

import numpy as np
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Footer, Message, Schema
from mcap.stream_reader import CRCValidationError, StreamReader

from .cdr import decode_pose_array
from .definitions import POSE_ARRAY
from .errors import BagError, MsgError
from .metadata_yaml import load_metadata

__all__ = ["BagMessage", "RecoveryInfo", "PoseSeries", "BagReader", "read_pose_frames"]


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
