"""What every container reader hands to the decoder: topics of raw serialised messages.

MCAP files, ROS 2 bag folders and ROS 1 bags differ in how they store messages, not in what they
store. Each reader turns a file into a :class:`RawRecording`: per topic, the message type, its
definition text, the log times (integer nanoseconds) and the serialised payloads as one byte buffer
with offsets. Decoding (:mod:`pipeline.io.decode`) is the same for all of them.
"""

from __future__ import annotations

import mmap
import sys
import threading
from dataclasses import dataclass, field

import numpy as np

from rehab_core.errors import RecordingError


class DamagedRecordingError(RecordingError):
    """A reader found damage it can name (cut short, CRC mismatch, failed integrity check).

    Unlike other parse failures, these are not handed to the library readers
    (:mod:`pipeline.io.library`) as a fallback: the file is known to be damaged, and reading it
    anyway is what ``allow_truncated`` is for.
    """



def new_buffer(n_bytes: int) -> np.ndarray:
    """An uninitialised uint8 array of ``n_bytes``, backed by transparent huge pages when it is large.

    Filling a fresh buffer of tens of MB costs one page fault per page when it is first written.
    An anonymous mapping advised ``MADV_HUGEPAGE`` takes one fault per 2 MiB instead of per 4 KiB
    (measured on the 67 MB of the bench-io recording: the buffer costs 10 ms of CPU filled this way,
    35 ms mapped up front with ``MAP_POPULATE``, which faults every 4 KiB page in the kernel). Where
    the advice does not exist (not Linux), or for small buffers, it is ``np.empty``.
    """
    advice = getattr(mmap, "MADV_HUGEPAGE", None)
    if n_bytes < (8 << 20) or advice is None or not sys.platform.startswith("linux"):
        return np.empty(n_bytes, np.uint8)
    try:
        region = mmap.mmap(-1, n_bytes, flags=mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS)
        region.madvise(advice)
    except (OSError, ValueError):  # pragma: no cover - no memory for the mapping: let numpy say so
        return np.empty(n_bytes, np.uint8)
    return np.frombuffer(region, np.uint8)  # the array keeps the mapping alive


_REUSED = threading.local()
#: Largest buffer :func:`reused_buffer` keeps for this thread's next recording.
REUSED_MAX_BYTES = 256 << 20


def reused_buffer(n_bytes: int) -> np.ndarray:
    """A uint8 array of ``n_bytes`` (contents undefined): the one this thread filled last, when nothing
    refers to it any more, else a fresh :func:`new_buffer`.

    A reader that decompresses a recording's chunks into one buffer of tens of MB would have the
    kernel map and zero a fresh one for every file (system time). This thread's last buffer is
    taken again only if no array, topic or recording still holds a view of it (its reference count
    says so: a view of it refers to it, numpy does not look through it to its memory), so that a
    recording still in use is never overwritten (issue 15). Buffers over :data:`REUSED_MAX_BYTES`
    are not kept.
    """
    buf = getattr(_REUSED, "buf", None)
    # references: the thread-local slot, ``buf`` here, and getrefcount's argument
    if buf is not None and buf.size >= n_bytes and sys.getrefcount(buf) == 3:
        return buf[:n_bytes]
    buf = new_buffer(n_bytes)
    if n_bytes <= REUSED_MAX_BYTES:
        _REUSED.buf = buf
    return buf


class UnsafeRecordingError(DamagedRecordingError):
    """The recording asks the reader to open a file outside its own folder (``..``, an absolute path,
    a link): refused, and never handed to a library that would follow it."""


@dataclass(frozen=True)
class Payloads:
    """Serialised messages: ``data[offsets[i] : offsets[i] + lengths[i]]`` is message i."""

    data: np.ndarray  # uint8, shape (n_bytes,)
    offsets: np.ndarray  # int64, shape (n,)
    lengths: np.ndarray  # int64, shape (n,)

    def __len__(self) -> int:
        return int(self.offsets.shape[0])

    def __getitem__(self, i: int) -> bytes:
        start = int(self.offsets[i])
        return self.data[start:start + int(self.lengths[i])].tobytes()

    @classmethod
    def from_rows(cls, rows: np.ndarray) -> "Payloads":
        """Messages of equal length, one per row of a ``(n, length)`` uint8 array."""
        n, length = rows.shape
        return cls(np.ascontiguousarray(rows).reshape(-1), np.arange(n, dtype=np.int64) * length,
                   np.full(n, length, dtype=np.int64))

    @classmethod
    def from_list(cls, messages: list[bytes]) -> "Payloads":
        lengths = np.fromiter((len(m) for m in messages), dtype=np.int64, count=len(messages))
        offsets = np.zeros(len(messages), dtype=np.int64)
        if len(messages) > 1:
            np.cumsum(lengths[:-1], out=offsets[1:])
        return cls(np.frombuffer(b"".join(messages), dtype=np.uint8), offsets, lengths)

    def take(self, index: np.ndarray) -> "Payloads":
        """The messages at ``index`` (no copy of the byte buffer)."""
        return Payloads(self.data, self.offsets[index], self.lengths[index])

    def fixed_length(self) -> int | None:
        """The common length of every message, or None when lengths differ (or there are none)."""
        if len(self) == 0 or np.any(self.lengths != self.lengths[0]):
            return None
        return int(self.lengths[0])


@dataclass(frozen=True)
class RawTopic:
    """One topic of a recording, undecoded.

    Attributes
    ----------
    name : str
        Topic name, e.g. ``/joint_states``.
    msgtype : str
        Message type as ``pkg/Type`` (``sensor_msgs/JointState``).
    encoding : {"cdr", "ros1"}
        Serialisation of the payloads.
    definition : str
        Message definition text with its dependencies ("" when the file stores none).
    log_time_ns : ndarray of int64, shape (n,)
        Time each message was logged, in file order.
    payloads : Payloads
    claimed_count : int or None
        Message count the file's index / metadata claims for this topic.
    units : dict of str -> str
        Units of fields the container itself states (C3D point and analog units, units in a CSV
        header), by field path in both spellings (``values[RASI.x]`` and ``values[0]``); empty for
        ROS messages, whose fields carry no units.
    """

    name: str
    msgtype: str
    encoding: str
    definition: str
    log_time_ns: np.ndarray
    payloads: Payloads
    claimed_count: int | None = None
    units: dict = field(default_factory=dict, compare=False)

    @property
    def count(self) -> int:
        return len(self.payloads)


def interleave(topics: list[RawTopic]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The messages of several topics in global log-time order (ties: topic order), as a recorder
    writes them.

    Returns
    -------
    which : int64, shape (n_total,)
        Index of each message's topic in ``topics``.
    index : int64, shape (n_total,)
        Index of the message within its topic.
    log_time_ns : int64, shape (n_total,)
    """
    if not topics:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros(0, np.int64)
    times = np.concatenate([t.log_time_ns.astype(np.int64) for t in topics])
    which = np.concatenate([np.full(t.count, i, np.int64) for i, t in enumerate(topics)])
    index = np.concatenate([np.arange(t.count, dtype=np.int64) for t in topics])
    order = np.lexsort((which, times))
    return which[order], index[order], times[order]


@dataclass
class RawRecording:
    """Everything a container reader found in one recording."""

    path: str
    format: str  # "mcap", "rosbag2-sqlite3", "rosbag2-mcap", "ros1"
    topics: dict[str, RawTopic]
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    claimed_total: int | None = None
    #: which reader read it: "fast" (this project's) or the library (``"library: rosbags.rosbag1"``)
    reader: str = "fast"
    #: whether message payloads are covered by checksums the reader verified: "crc" (MCAP chunk /
    #: data-section CRCs), or "none" (ROS 1 bags, sqlite3 storage, MCAP files with zero CRCs)
    payload_checks: str = "none"

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())
