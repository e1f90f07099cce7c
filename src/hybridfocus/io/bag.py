"""Camera frames from recorded robot logs: ROS 1 bags, ROS 2 bags and MCAP files (L3).

* ``*.bag`` - a ROS 1 bag (read with ``rosbags``; message definitions come from the bag);
* a folder holding ``metadata.yaml`` - a ROS 2 bag, sqlite3 or MCAP storage (``rosbags``);
* ``*.mcap`` - a bare MCAP file with ROS 2 (CDR) or ROS 1 messages (``mcap``).

Images come from one topic of type ``sensor_msgs/Image`` (encodings ``bgr8``, ``rgb8``,
``bgra8``, ``rgba8``, ``mono8``, ``mono16``, ``8UC1``, ``8UC3``, ``16UC1``, Bayer 8-bit,
``yuv422``/``uyvy`` and ``yuv422_yuy2``/``yuyv``) or ``sensor_msgs/CompressedImage`` (JPEG,
PNG). With no topic given the log must hold exactly one image topic. Timestamps are the
header stamps (the log's receive time where a header stamp is zero), relative to the first
frame.

``rosbags`` and ``mcap`` are imported lazily; errors are
:class:`~hybridfocus.io.frames.FrameSourceError` naming the file (and topic or message) with
what to do.
"""

from __future__ import annotations

import logging
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

import numpy as np

from .frames import FrameSource, FrameSourceError, _cv2

__all__ = ["BagSource", "is_bag", "IMAGE_MSGTYPES", "image_from_msg", "image_from_compressed", "message_pixels", "stamp_ns_of"]

#: ROS 2 spelling of the image message types (ROS 1 names are normalised to it)
IMAGE_MSGTYPES = ("sensor_msgs/msg/Image", "sensor_msgs/msg/CompressedImage")

# ROS names the Bayer pattern by its first row, OpenCV by the second (as cv_bridge maps them)
_BAYER = {"bayer_rggb8": "COLOR_BayerBG2BGR", "bayer_bggr8": "COLOR_BayerRG2BGR",
          "bayer_gbrg8": "COLOR_BayerGR2BGR", "bayer_grbg8": "COLOR_BayerGB2BGR"}
# encoding -> (channels, dtype, OpenCV conversion to BGR or None)
_RAW = {
    "bgr8": (3, np.uint8, None), "8UC3": (3, np.uint8, None), "rgb8": (3, np.uint8, "COLOR_RGB2BGR"),
    "bgra8": (4, np.uint8, "COLOR_BGRA2BGR"), "rgba8": (4, np.uint8, "COLOR_RGBA2BGR"),
    "mono8": (1, np.uint8, None), "8UC1": (1, np.uint8, None),
    "mono16": (1, np.uint16, None), "16UC1": (1, np.uint16, None),
    "yuv422": (2, np.uint8, "COLOR_YUV2BGR_UYVY"), "uyvy": (2, np.uint8, "COLOR_YUV2BGR_UYVY"),
    "yuv422_yuy2": (2, np.uint8, "COLOR_YUV2BGR_YUY2"), "yuyv": (2, np.uint8, "COLOR_YUV2BGR_YUY2"),
    **{k: (1, np.uint8, v) for k, v in _BAYER.items()},
}

log = logging.getLogger(__name__)


def is_bag(path: str | os.PathLike) -> bool:
    """True for a ``.bag`` or ``.mcap`` file, or a folder with a ROS 2 bag's ``metadata.yaml``."""
    p = Path(path)
    if p.is_dir():
        return (p / "metadata.yaml").is_file()
    return p.suffix.lower() in (".bag", ".mcap")


def stamp_ns_of(header: Any) -> int:
    """Integer nanoseconds of a header stamp: ROS 2 (and rosbags) ``sec``/``nanosec``, ROS 1
    (rospy) ``secs``/``nsecs``."""
    st = header.stamp
    if hasattr(st, "nanosec"):
        return int(st.sec) * 1_000_000_000 + int(st.nanosec)
    return int(st.secs) * 1_000_000_000 + int(st.nsecs)


def _buffer(data: Any) -> np.ndarray:
    """A message's ``uint8[]`` field (bytes, array.array, ndarray or list) as a uint8 array, without copying a buffer."""
    try:
        return np.frombuffer(data, np.uint8)
    except TypeError:
        return np.asarray(data, dtype=np.uint8)


def message_pixels(msg: Any, channels: int, dtype: Any, what: str) -> np.ndarray:
    """The (H, W, channels) pixels of an image message, its row stride and byte order honoured."""
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = w * channels * np.dtype(dtype).itemsize
    data = _buffer(msg.data)
    if h < 1 or w < 1:
        raise FrameSourceError(f"{what}: a {w}x{h} {msg.encoding} image has no pixels; the recording is damaged")
    if step < row_bytes:
        raise FrameSourceError(f"{what}: a {w}x{h} {msg.encoding} image needs a row step of at least {row_bytes} bytes, "
                               f"the message says {step}; the recording is damaged")
    if data.size < h * step:
        raise FrameSourceError(f"{what}: a {w}x{h} {msg.encoding} image with step {step} needs {h * step} bytes but "
                               f"the message holds {data.size}; the recording is damaged")
    rows = data[: h * step].reshape(h, step)[:, :row_bytes]
    pix = np.ascontiguousarray(rows).view(np.dtype(dtype).newbyteorder(">" if msg.is_bigendian else "<"))
    return pix.astype(dtype, copy=False).reshape(h, w, channels)


def _normalise_type(msgtype: str) -> str:
    """``sensor_msgs/Image`` (ROS 1) -> ``sensor_msgs/msg/Image``."""
    parts = msgtype.split("/")
    return f"{parts[0]}/msg/{parts[1]}" if len(parts) == 2 else msgtype


def image_from_msg(msg: Any, what: str) -> np.ndarray:
    """Pixels of a ``sensor_msgs/Image`` as an OpenCV image (BGR, grey or 16-bit grey).

    Parameters
    ----------
    msg : object
        With ``height``, ``width``, ``encoding``, ``is_bigendian``, ``step`` and ``data``
        (uint8 buffer of ``height * step`` bytes).
    what : str
        Names the message in errors.

    Returns
    -------
    ndarray, shape (H, W, 3) or (H, W), uint8 or uint16
    """
    enc = str(msg.encoding)
    if enc not in _RAW:
        raise FrameSourceError(f"{what}: image encoding {enc!r} is not supported; "
                               f"record one of {', '.join(sorted(_RAW))}, or a CompressedImage")
    ch, dtype, conv = _RAW[enc]
    pix = message_pixels(msg, ch, dtype, what)
    if ch == 1:
        pix = pix[:, :, 0]
    if conv is None:
        return pix
    if "YUV" in conv and pix.shape[1] % 2:
        raise FrameSourceError(f"{what}: a {enc} image packs two pixels in four bytes, so its width must be even; "
                               f"this one is {pix.shape[1]} px wide; the recording is damaged")
    cv2 = _cv2()
    return cv2.cvtColor(pix, getattr(cv2, conv))


def image_from_compressed(msg: Any, what: str) -> np.ndarray:
    """Decode a ``sensor_msgs/CompressedImage`` (JPEG or PNG) to a BGR or grey image."""
    cv2 = _cv2()
    fmt = str(getattr(msg, "format", ""))
    if "compressedDepth" in fmt:
        raise FrameSourceError(f"{what}: compressedDepth images are depth maps, not camera frames; pick the colour topic")
    buf = _buffer(msg.data)
    img = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED) if buf.size else None
    if img is None:
        raise FrameSourceError(f"{what}: the compressed image (format {fmt!r}, {buf.size} bytes) cannot be decoded; "
                               "the recording is damaged or not JPEG/PNG")
    if img.ndim == 3 and img.shape[2] == 3 and "rgb8" in fmt.split(";")[0]:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    return img


class BagSource(FrameSource):
    """Frames from an image topic of a ROS 1 bag, a ROS 2 bag folder or an MCAP file.

    Parameters
    ----------
    path : str or Path
        The log (see the module docstring).
    topic : str, optional
        Image topic; default: the log's only image topic.
    fps : float, optional
        Frame rate that defines timestamps instead of the message stamps.
    max_frames : int, optional
        Stop after this many frames.
    """

    #: False for a subclass that also reads logs without a camera (:class:`~hybridfocus.io.robot_log.RobotLogSource`)
    requires_images = True

    def __init__(self, path: str | os.PathLike, topic: str | None = None, fps: float | None = None,
                 max_frames: int | None = None) -> None:
        super().__init__(fps, max_frames)
        self.path = Path(path)
        self.name = f"bag {str(path)!r}"
        if not self.path.exists():
            raise FileNotFoundError(f"{self.name} does not exist")
        self._mcap = self.path.is_file() and self.path.suffix.lower() == ".mcap"
        self._scanned = False  # a ROS 1 bag read by scanning its records (index missing or damaged)
        self.topic_types: dict[str, str] = {}
        topics = self._image_topics()  # topic -> (msgtype, count)
        self.topic, self.msgtype, self._count = None, "", 0
        if not topics and not self.requires_images:
            return
        if not topics:
            raise FrameSourceError(f"{self.name} holds no sensor_msgs/Image or CompressedImage topic "
                                   f"(topics: {', '.join(self._all_topics) or 'none'})")
        if topic is None:
            if len(topics) > 1:
                raise FrameSourceError(f"{self.name} holds several image topics ({', '.join(sorted(topics))}); "
                                       "choose one with --topic")
            topic = next(iter(topics))
        elif topic not in topics:
            raise FrameSourceError(f"{self.name} has no image topic {topic!r}; its image topics: {', '.join(sorted(topics))}")
        self.topic = topic
        self.msgtype, self._count = topics[topic]
        self.name = f"bag {str(path)!r}, topic {topic}"

    @property
    def frame_count(self) -> int | None:
        n = self._count
        return n if self.max_frames is None or n is None else min(n, self.max_frames)

    # ---- listing
    def _image_topics(self) -> dict[str, tuple[str, int | None]]:
        if self._mcap:
            return self._mcap_topics()
        hl = _rosbags()
        try:
            with hl.AnyReader([self.path], default_typestore=_typestore()) as reader:
                conns = list(reader.connections)  # the reader empties its list on close
        except Exception as exc:  # rosbags raises several reader-specific errors
            if self.path.is_file() and self.path.suffix.lower() == ".bag":
                return self._scan_topics(exc)
            raise FrameSourceError(f"{self.name} cannot be read ({type(exc).__name__}: {exc}); "
                                   "check that it is a complete ROS 1 bag or ROS 2 bag folder") from None
        self._all_topics = sorted({c.topic for c in conns})
        self.topic_types = {c.topic: _normalise_type(c.msgtype) for c in conns}
        out: dict[str, tuple[str, int | None]] = {}
        for c in conns:
            t = _normalise_type(c.msgtype)
            if t in IMAGE_MSGTYPES:
                prev = out.get(c.topic, (t, 0))[1] or 0
                out[c.topic] = (t, prev + int(c.msgcount))
        return out

    def _scan_topics(self, why: Exception) -> dict[str, tuple[str, int | None]]:
        """List a ROS 1 bag whose index rosbags cannot use by walking its records (as rosbag reindex)."""
        from ._bag1_scan import BagScan, scan_bag1

        scan = BagScan()
        try:
            for _ in scan_bag1(self.path, topic="", scan=scan):
                pass
        except ValueError as exc:
            raise FrameSourceError(f"{self.name} cannot be read ({type(why).__name__}: {why}; scanning it: {exc}); "
                                   "check that it is a ROS 1 bag") from None
        if not scan.connections:
            raise FrameSourceError(f"{self.name} cannot be read ({type(why).__name__}: {why}) and holds no whole "
                                   "connection record; nothing in it can be recovered")
        self._scanned = True
        log.warning("%s: index unusable (%s); read by scanning its %d chunks, as `rosbag reindex` would", self.name,
                    why, scan.n_chunks)
        self._lose("the bag index", f"missing or damaged ({why}); the messages were found by scanning the file")
        if scan.lost_bytes:
            self._lose("the end of the bag", f"{scan.lost_bytes} bytes after the last whole record (cut off while "
                       "recording?); whole messages of a torn last chunk are kept")
        self._all_topics = sorted({c.topic for c in scan.connections.values()})
        self.topic_types = {c.topic: _normalise_type(c.msgtype) for c in scan.connections.values()}
        out: dict[str, tuple[str, int | None]] = {}
        for c in scan.connections.values():
            t = _normalise_type(c.msgtype)
            if t in IMAGE_MSGTYPES:
                out[c.topic] = (t, out.get(c.topic, (t, 0))[1] + c.count)
        return out

    def _mcap_topics(self) -> dict[str, tuple[str, int | None]]:
        reader_mod = _mcap()
        try:
            with open(self.path, "rb") as fh:
                summary = reader_mod.make_reader(fh).get_summary()
        except Exception as exc:
            return self._mcap_scan_topics(f"{type(exc).__name__}: {exc}")
        if summary is None:
            return self._mcap_scan_topics("no summary section (an unfinished recording?)")
        counts = summary.statistics.channel_message_counts if summary.statistics else {}
        self._all_topics = sorted({ch.topic for ch in summary.channels.values()})
        self.topic_types = {ch.topic: _normalise_type(summary.schemas[ch.schema_id].name)
                            for ch in summary.channels.values() if ch.schema_id in summary.schemas}
        out: dict[str, tuple[str, int | None]] = {}
        for cid, ch in summary.channels.items():
            schema = summary.schemas.get(ch.schema_id)
            t = _normalise_type(schema.name) if schema else ""
            if t in IMAGE_MSGTYPES and ch.message_encoding in ("cdr", "ros1"):
                out[ch.topic] = (t, counts.get(cid))
        return out

    # ---- reading
    def _decode(self, msg: Any, index: int) -> np.ndarray:
        what = f"{self.name}, message {index}"
        if self.msgtype.endswith("CompressedImage"):
            return image_from_compressed(msg, what)
        return image_from_msg(msg, what)

    @staticmethod
    def _stamp(msg: Any, log_ns: int) -> int:
        ns = stamp_ns_of(msg.header)
        return ns if ns > 0 else int(log_ns)

    def _messages(self) -> Iterator[tuple[Any, int]]:
        for _topic, msg, log_ns in self._topic_messages((self.topic,)):
            yield msg, log_ns

    def _topic_messages(self, topics: tuple[str, ...]) -> Iterator[tuple[str, Any, int]]:
        """``(topic, message, log_ns)`` of the given topics, in the log's time order."""
        wanted = set(topics)
        if self._mcap:
            yield from self._mcap_messages(wanted)
            return
        if self._scanned:
            from ._bag1_scan import scan_bag1

            ros1 = _typestore(ros1=True)
            for conn, log_ns, raw in scan_bag1(self.path, topic=wanted):
                yield conn.topic, ros1.deserialize_ros1(raw, _normalise_type(conn.msgtype)), log_ns
            return
        hl = _rosbags()
        with hl.AnyReader([self.path], default_typestore=_typestore()) as reader:
            conns = [c for c in reader.connections if c.topic in wanted]
            for conn, log_ns, raw in reader.messages(connections=conns):
                yield conn.topic, reader.deserialize(raw, conn.msgtype), log_ns

    def _mcap_records(self) -> Iterator[Any]:
        """The records of an MCAP file from its start, up to the first damaged or missing byte
        (``mcap``'s stream reader; chunks come decompressed); the damage is recorded in losses."""
        from mcap.stream_reader import StreamReader

        with open(self.path, "rb") as fh:
            try:
                yield from StreamReader(fh).records
            except Exception as exc:  # a cut-off or damaged record ends what can be read
                if not getattr(self, "_mcap_end_lost", False):
                    self._mcap_end_lost = True
                    self._lose("the end of the MCAP file", f"unreadable after the last whole record ({type(exc).__name__}: {exc})")

    def _mcap_scan_topics(self, why: str) -> dict[str, tuple[str, int | None]]:
        """List an MCAP file without a usable summary by reading its records (as `mcap recover` does)."""
        from mcap.records import Channel, Message, Schema

        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        counts: dict[int, int] = {}
        try:
            for rec in self._mcap_records():
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    counts[rec.channel_id] = counts.get(rec.channel_id, 0) + 1
        except Exception as exc:
            raise FrameSourceError(f"{self.name} cannot be read ({why}; scanning it: {type(exc).__name__}: {exc}); "
                                   "check that it is an MCAP file") from None
        if not channels:
            raise FrameSourceError(f"{self.name} cannot be read ({why}) and holds no whole channel record; "
                                   "nothing in it can be recovered")
        self._mcap_scanned = {cid: ch for cid, ch in channels.items()}
        self._mcap_schemas = schemas
        log.warning("%s: %s; read by scanning its records", self.name, why)
        self._lose("the MCAP summary and index", f"{why}; the messages were found by scanning the file")
        self._all_topics = sorted({ch.topic for ch in channels.values()})
        self.topic_types = {ch.topic: _normalise_type(schemas[ch.schema_id].name)
                            for ch in channels.values() if ch.schema_id in schemas}
        out: dict[str, tuple[str, int | None]] = {}
        for cid, ch in channels.items():
            schema = schemas.get(ch.schema_id)
            t = _normalise_type(schema.name) if schema else ""
            if t in IMAGE_MSGTYPES and ch.message_encoding in ("cdr", "ros1"):
                out[ch.topic] = (t, out.get(ch.topic, (t, 0))[1] + counts.get(cid, 0))
        return out

    def _mcap_messages(self, topics: set[str]) -> Iterator[tuple[str, Any, int]]:
        reader_mod = _mcap()
        ros2 = _typestore()
        ros1 = _typestore(ros1=True)

        def decode(encoding: str, schema_name: str, data: bytes) -> Any:
            t = _normalise_type(schema_name)
            return ros1.deserialize_ros1(data, t) if encoding == "ros1" else ros2.deserialize_cdr(data, t)

        scanned = getattr(self, "_mcap_scanned", None)
        if scanned is not None:
            from mcap.records import Message

            schemas = self._mcap_schemas
            ids = {cid for cid, ch in scanned.items() if ch.topic in topics and ch.schema_id in schemas}
            for rec in self._mcap_records():
                if isinstance(rec, Message) and rec.channel_id in ids:
                    ch = scanned[rec.channel_id]
                    yield ch.topic, decode(ch.message_encoding, schemas[ch.schema_id].name, rec.data), rec.log_time
            return
        with open(self.path, "rb") as fh:
            for schema, channel, message in reader_mod.make_reader(fh).iter_messages(topics=sorted(topics)):
                yield channel.topic, decode(channel.message_encoding, schema.name, message.data), message.log_time

    def _frames(self) -> Iterator[tuple[int | None, np.ndarray]]:
        t0: int | None = None
        with self._read_errors():
            for i, (msg, log_ns) in enumerate(self._messages()):
                ns = self._stamp(msg, log_ns)
                t0 = ns if t0 is None else t0
                yield ns - t0, self._decode(msg, i)

    @contextmanager
    def _read_errors(self) -> Iterator[None]:
        """Whatever a reader or a message decoder raises mid-log becomes a FrameSourceError naming the log."""
        try:
            yield
        except FrameSourceError:
            raise
        except Exception as exc:
            raise FrameSourceError(f"{self.name}: reading failed ({type(exc).__name__}: {exc}); "
                                   "the recording may be cut short or damaged") from None


def _rosbags():
    try:
        from rosbags import highlevel
    except ImportError as exc:
        raise ImportError("reading ROS bags needs rosbags: pip install 'hybridfocus[bags]'") from exc
    return highlevel


def _mcap():
    try:
        from mcap import reader
    except ImportError as exc:
        raise ImportError("reading MCAP files needs mcap: pip install 'hybridfocus[bags]'") from exc
    return reader


def _typestore(ros1: bool = False):
    try:
        from rosbags.typesys import Stores, get_typestore
    except ImportError as exc:
        raise ImportError("reading ROS messages needs rosbags: pip install 'hybridfocus[bags]'") from exc
    return get_typestore(Stores.ROS1_NOETIC if ros1 else Stores.LATEST)
