"""Read a ROS 1 bag (format 2.0) whose index is missing or damaged, as ``rosbag reindex`` would (L3).

A bag cut off while recording (power loss, full disk, a killed ``rosbag record``) has its
chunks but not the index records and chunk infos written at close, and the bag header still
says ``index_pos = 0`` or points past the end: ``rosbags`` refuses it ("Bag index looks
damaged"). This module walks the records from the start instead:

* ``0x05`` chunk records are decompressed (``none``, ``bz2``, ``lz4``), and their inner
  ``0x07`` connection and ``0x02`` message records are read; the last, torn, chunk is
  decompressed as far as its bytes go and its whole records are kept;
* everything after the last whole record is reported as lost.

Only the record framing is parsed here (format: http://wiki.ros.org/Bags/Format/2.0); messages
are deserialised by the caller (``rosbags``' ROS 1 type store).
"""

from __future__ import annotations

import bz2
import struct
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

__all__ = ["BagScan", "ScannedConnection", "scan_bag1"]

MAGIC = b"#ROSBAG V2.0\n"
_OP_MSG, _OP_BAG_HEADER, _OP_CHUNK, _OP_CONNECTION = 0x02, 0x03, 0x05, 0x07


@dataclass
class ScannedConnection:
    """A connection record: its id, topic and message type (``pkg/Type``)."""

    conn_id: int
    topic: str
    msgtype: str
    count: int = 0


@dataclass
class BagScan:
    """What a scan of a bag found.

    Attributes
    ----------
    connections : dict
        Connection id -> :class:`ScannedConnection` (with its message count).
    lost_bytes : int
        Bytes after the last whole record (a torn chunk or record).
    n_chunks : int
        Chunks read (the last may be partial).
    """

    connections: dict[int, ScannedConnection] = field(default_factory=dict)
    lost_bytes: int = 0
    n_chunks: int = 0


def _fields(header: bytes) -> dict[str, bytes]:
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(header):
        (n,) = struct.unpack_from("<I", header, pos)
        pos += 4
        if n > len(header) - pos:
            raise ValueError("torn record header")
        name, sep, value = header[pos : pos + n].partition(b"=")
        if not sep:
            raise ValueError("record header field without '='")
        out[name.decode("ascii", "replace")] = value
        pos += n
    return out


def _records(buf: bytes, start: int = 0) -> Iterator[tuple[dict[str, bytes], bytes, int]]:
    """(header fields, data, end offset) of the whole records of ``buf`` from ``start``."""
    pos = start
    while pos + 4 <= len(buf):
        (hlen,) = struct.unpack_from("<I", buf, pos)
        if hlen > len(buf) - pos - 8:
            return
        header = buf[pos + 4 : pos + 4 + hlen]
        (dlen,) = struct.unpack_from("<I", buf, pos + 4 + hlen)
        d0 = pos + 8 + hlen
        if dlen > len(buf) - d0:
            return
        try:
            fields = _fields(header)
        except ValueError:
            return
        yield fields, buf[d0 : d0 + dlen], d0 + dlen
        pos = d0 + dlen


def _decompress(kind: str, data: bytes) -> bytes:
    """The chunk's bytes, as far as they can be decompressed (a torn chunk gives a prefix)."""
    if kind == "none":
        return data
    if kind == "bz2":
        d = bz2.BZ2Decompressor()
        try:
            return d.decompress(data)
        except (OSError, EOFError, ValueError):
            return b""
    if kind == "lz4":
        import lz4.frame

        d = lz4.frame.LZ4FrameDecompressor()
        try:
            return d.decompress(data)
        except RuntimeError:
            return b""
    raise ValueError(f"unknown chunk compression {kind!r}")


def _connection(fields: dict[str, bytes], data: bytes) -> ScannedConnection:
    (cid,) = struct.unpack("<I", fields["conn"])
    inner = _fields(data)
    topic = (inner.get("topic") or fields.get("topic", b"")).decode("utf-8", "replace")
    return ScannedConnection(cid, topic, inner.get("type", b"").decode("ascii", "replace"))


def scan_bag1(path: str | Path, topic: str | set[str] | None = None, scan: BagScan | None = None
              ) -> Iterator[tuple[ScannedConnection, int, bytes]]:
    """Yield ``(connection, time_ns, raw message)`` of every whole message record of a bag, in file order.

    Parameters
    ----------
    path : path-like
        The ``.bag`` file.
    topic : str, optional
        Only this topic's (or these topics') messages (connections are still all recorded in ``scan``).
    scan : BagScan, optional
        Filled with the connections, message counts and lost bytes as the scan goes.

    Raises
    ------
    ValueError
        If the file is not a ROS 1 bag of format 2.0.
    """
    scan = BagScan() if scan is None else scan
    data = Path(path).read_bytes()
    if not data.startswith(MAGIC):
        raise ValueError(f"{path} is not a ROS 1 bag of format 2.0 (no '#ROSBAG V2.0' line)")
    end = len(MAGIC)
    for fields, body, rec_end in _records(data, len(MAGIC)):
        op = fields.get("op", b"\xff")[:1]
        if op == bytes([_OP_CHUNK]):
            scan.n_chunks += 1
            inner = _decompress(fields.get("compression", b"none").decode("ascii", "replace"), body)
            yield from _inner(inner, topic, scan)
        elif op == bytes([_OP_CONNECTION]):
            c = _connection(fields, body)
            scan.connections.setdefault(c.conn_id, c)
        end = rec_end
    # a torn last chunk: its header is whole but its data is cut; read what decompresses
    tail = data[end:]
    scan.lost_bytes = len(tail)
    if len(tail) > 8:
        (hlen,) = struct.unpack_from("<I", tail, 0)
        if 0 < hlen <= len(tail) - 8:
            try:
                fields = _fields(tail[4 : 4 + hlen])
            except ValueError:
                fields = {}
            if fields.get("op", b"")[:1] == bytes([_OP_CHUNK]):
                body = tail[8 + hlen :]
                inner = _decompress(fields.get("compression", b"none").decode("ascii", "replace"), body)
                scan.n_chunks += 1
                yield from _inner(inner, topic, scan)


def _inner(buf: bytes, topic: str | set[str] | None, scan: BagScan) -> Iterator[tuple[ScannedConnection, int, bytes]]:
    for fields, body, _ in _records(buf):
        op = fields.get("op", b"\xff")[:1]
        if op == bytes([_OP_CONNECTION]):
            c = _connection(fields, body)
            scan.connections.setdefault(c.conn_id, c)
        elif op == bytes([_OP_MSG]) and "conn" in fields and "time" in fields:
            (cid,) = struct.unpack("<I", fields["conn"])
            conn = scan.connections.get(cid)
            if conn is None:
                continue
            conn.count += 1
            if topic is None or (conn.topic == topic if isinstance(topic, str) else conn.topic in topic):
                sec, nsec = struct.unpack("<II", fields["time"])
                yield conn, sec * 1_000_000_000 + nsec, body
