"""Reader for MRPT ``.rawlog`` files holding 2D laser scans and odometry (L3, I/O).

A rawlog is a (possibly gzip-compressed) sequence of MRPT-serialised objects. Each
object is written as a header byte ``0x80 | len(class_name)``, the class name, a
version byte, the class's fields and an end byte ``0x88``. Fields are little-endian;
nested objects (a pose inside a scan, a scan inside a sensory frame) use the same
framing. This module understands the classes needed for planar SLAM data sets of the
"actions + observations" kind, as found in Debian's ``mrpt-common`` package:

- ``CSensoryFrame`` (versions 2) holding ``CObservation2DRangeScan`` (versions 4-7),
- ``CActionCollection`` holding ``CActionRobotMovement2D`` (versions 4-6, odometry),
- ``CPose2D`` (version 1), ``CPose3D`` (versions 0-2), ``CMatrix``/``CMatrixD``.

The layout was worked out from the MRPT serialisation format description; no MRPT code
is used. Other classes raise :class:`RawlogFormatError` naming the class, because MRPT
objects carry no length prefix and cannot be skipped.
"""

from __future__ import annotations

import gzip
import logging
import math
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import BinaryIO, Iterator

import numpy as np

from ..types import LaserScan2D, Pose2D

__all__ = ["RawlogFormatError", "RawlogScan", "RawlogOdometry", "read_rawlog", "integrate_odometry"]

log = logging.getLogger(__name__)

_END_FLAG = 0x88
# MRPT timestamps count 100 ns intervals since 1601-01-01 (Windows FILETIME).
_FILETIME_UNIX_EPOCH = 116444736000000000


class RawlogFormatError(ValueError):
    """The file is not a rawlog this reader understands."""


@dataclass(frozen=True)
class RawlogScan:
    """One planar laser scan from a rawlog.

    Attributes
    ----------
    scan : LaserScan2D
        Ranges in metres, beams counter-clockwise; invalid returns set to NaN.
    sensor_pose : Pose2D
        Laser pose in the robot frame (the 3D pose projected onto the plane).
    sensor_height_m : float
        Height of the laser above the robot frame origin.
    label : str
        The sensor label stored in the file.
    """

    scan: LaserScan2D
    sensor_pose: Pose2D
    sensor_height_m: float
    label: str


@dataclass(frozen=True)
class RawlogOdometry:
    """One odometry increment (pose change in the previous robot frame)."""

    delta: Pose2D
    stamp_ns: int


def _filetime_to_ns(t: int) -> int:
    if t == 0 or t == 0xFFFFFFFFFFFFFFFF:
        return 0
    return (int(t) - _FILETIME_UNIX_EPOCH) * 100


class _Reader:
    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, n: int) -> bytes:
        if self.pos + n > len(self.data):
            raise RawlogFormatError(f"unexpected end of file at byte {self.pos} (wanted {n} more bytes)")
        b = self.data[self.pos : self.pos + n]
        self.pos += n
        return b

    def unpack(self, fmt: str) -> tuple:
        return struct.unpack("<" + fmt, self.take(struct.calcsize("<" + fmt)))

    def u8(self) -> int:
        return self.take(1)[0]

    def u32(self) -> int:
        return self.unpack("I")[0]

    def f32(self) -> float:
        return self.unpack("f")[0]

    def f64(self) -> float:
        return self.unpack("d")[0]

    def string(self) -> str:
        n = self.u32()
        return self.take(n).decode("latin-1")

    def header(self) -> tuple[str, int]:
        start = self.pos
        b = self.u8()
        if not b & 0x80:
            raise RawlogFormatError(
                f"object at byte {start} uses the pre-0.5.5 MRPT framing, which this reader does not support"
            )
        name = self.take(b & 0x7F).decode("latin-1")
        if name == "nullptr":
            return name, 0
        return name, self.u8()

    def end(self, name: str) -> None:
        flag = self.u8()
        if flag != _END_FLAG:
            raise RawlogFormatError(f"missing end flag after {name} (got 0x{flag:02x} at byte {self.pos - 1})")


def _read_matrix(r: _Reader) -> np.ndarray:
    name, version = r.header()
    if name not in ("CMatrixD", "CMatrix", "CMatrixF"):
        raise RawlogFormatError(f"expected a matrix, got {name}")
    rows, cols = r.u32(), r.u32()
    code = "f" if name in ("CMatrix", "CMatrixF") else "d"
    vals = np.array(r.unpack(f"{rows * cols}{code}"), dtype=np.float64).reshape(rows, cols)
    r.end(name)
    return vals


def _read_pose3d(r: _Reader) -> np.ndarray:
    """Return the 4x4 homogeneous matrix of a serialised CPose3D."""
    name, version = r.header()
    if name != "CPose3D":
        raise RawlogFormatError(f"expected CPose3D, got {name}")
    if version in (0, 1):
        hm = _read_matrix(r)
        if hm.shape != (4, 4):
            raise RawlogFormatError(f"CPose3D matrix must be 4x4, got {hm.shape}")
    elif version == 2:
        x, y, z, qr, qx, qy, qz = r.unpack("7d")
        hm = np.eye(4)
        hm[:3, 3] = (x, y, z)
        hm[:3, :3] = _quat_to_rot(qr, qx, qy, qz)
    else:
        raise RawlogFormatError(f"CPose3D version {version} is not supported")
    r.end(name)
    return hm


def _quat_to_rot(w: float, x: float, y: float, z: float) -> np.ndarray:
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def _read_pose2d(r: _Reader) -> Pose2D:
    name, version = r.header()
    if name != "CPose2D":
        raise RawlogFormatError(f"expected CPose2D, got {name}")
    if version == 0:
        x, y, phi = r.unpack("3f")
    elif version == 1:
        x, y, phi = r.unpack("3d")
    else:
        raise RawlogFormatError(f"CPose2D version {version} is not supported")
    r.end(name)
    return Pose2D(x, y, phi)


def _read_scan(r: _Reader, version: int) -> RawlogScan:
    if version not in (4, 5, 6, 7):
        raise RawlogFormatError(f"CObservation2DRangeScan version {version} is not supported")
    aperture = r.f32()
    right_to_left = bool(r.u8())
    max_range = r.f32()
    hm = _read_pose3d(r)
    if version < 6:
        _read_matrix(r)  # sensor pose covariance, unused
    n = r.u32()
    ranges = np.frombuffer(r.take(4 * n), dtype="<f4").astype(np.float32)
    valid = np.frombuffer(r.take(n), dtype=np.uint8) != 0
    r.f32()  # stdError
    stamp = r.unpack("Q")[0]
    r.f32()  # beamAperture
    label = ""
    if version >= 5:
        label = r.string()
        r.f32()  # deltaPitch
    if version == 6 and r.data[r.pos : r.pos + 1] != bytes([_END_FLAG]):
        # Files written by MRPT 1.x carry an intensity vector (uint32 count + int32s)
        # under version 6; seen in the SENA data set.
        r.take(4 * r.u32())
    elif version >= 7 and r.u8() and n:
        r.take(4 * n)  # intensities
    ranges = np.where(valid, ranges, np.float32(np.nan)).astype(np.float32)
    if n < 2:
        raise RawlogFormatError(f"a scan needs at least 2 beams, got {n}")
    inc = aperture / (n - 1)
    if right_to_left:
        angle_min, angle_inc = -aperture / 2, inc
    else:  # stored clockwise: flip to counter-clockwise
        ranges = ranges[::-1].copy()
        angle_min, angle_inc = -aperture / 2, inc
    scan = LaserScan2D(
        ranges_m=ranges,
        angle_min_rad=angle_min,
        angle_increment_rad=angle_inc,
        range_min_m=0.0,
        range_max_m=float(max_range),
        stamp_ns=_filetime_to_ns(stamp),
    )
    yaw = math.atan2(hm[1, 0], hm[0, 0])
    return RawlogScan(scan, Pose2D(hm[0, 3], hm[1, 3], yaw), float(hm[2, 3]), label)


def _read_odometry(r: _Reader, version: int) -> RawlogOdometry:
    if version not in (4, 5, 6):
        raise RawlogFormatError(f"CActionRobotMovement2D version {version} is not supported")
    method = r.unpack("i")[0]
    if method != 0:
        raise RawlogFormatError(f"only odometry-based robot movements are supported (estimation method {method})")
    delta = _read_pose2d(r)
    r.u32()  # motion model selection
    r.unpack("6f")  # gaussian model parameters
    r.u32()  # particle count
    r.unpack("6f" if version >= 5 else "4f")  # Thrun model parameters
    r.u8()
    r.unpack("2f")  # has velocities, linear, angular
    r.u8()
    r.unpack("2i")  # has encoders, left, right ticks
    stamp = r.unpack("Q")[0] if version >= 6 else 0
    return RawlogOdometry(delta, _filetime_to_ns(stamp))


def _read_object(r: _Reader) -> list[RawlogScan | RawlogOdometry]:
    name, version = r.header()
    out: list[RawlogScan | RawlogOdometry] = []
    if name in ("CSensoryFrame", "CActionCollection"):
        if name == "CSensoryFrame" and version != 2:
            raise RawlogFormatError(f"CSensoryFrame version {version} is not supported")
        n = r.u32()
        for _ in range(n):
            out.extend(_read_object(r))
    elif name == "CObservation2DRangeScan":
        out.append(_read_scan(r, version))
    elif name == "CActionRobotMovement2D":
        out.append(_read_odometry(r, version))
    else:
        raise RawlogFormatError(
            f"class {name} (version {version}) at byte {r.pos} is not supported by this reader; "
            "only 2D laser scans and odometry can be read"
        )
    r.end(name)
    return out


def _open_bytes(path: Path | str | BinaryIO) -> bytes:
    if hasattr(path, "read"):
        data = path.read()  # type: ignore[union-attr]
    else:
        p = Path(path)
        if not p.exists():
            raise FileNotFoundError(f"rawlog not found: {p}")
        data = p.read_bytes()
    if data[:2] == b"\x1f\x8b":
        data = gzip.decompress(data)
    return data


def read_rawlog(path: Path | str | BinaryIO) -> Iterator[RawlogScan | RawlogOdometry]:
    """Yield the scans and odometry increments of an MRPT rawlog, in file order.

    Parameters
    ----------
    path : path-like or binary file
        A ``.rawlog`` file, plain or gzip-compressed.

    Yields
    ------
    RawlogScan or RawlogOdometry
        Scans (ranges with invalid returns as NaN) and odometry increments.

    Raises
    ------
    RawlogFormatError
        When the file holds an object this reader does not understand.
    """
    r = _Reader(_open_bytes(path))
    n_obj = 0
    while r.pos < len(r.data):
        yield from _read_object(r)
        n_obj += 1
    log.debug("read %d top-level rawlog objects", n_obj)


def integrate_odometry(start: Pose2D, delta: Pose2D) -> Pose2D:
    """Compose a pose with an increment expressed in its own frame (SE(2) ``start (+) delta``)."""
    c, s = math.cos(start.yaw_rad), math.sin(start.yaw_rad)
    yaw = math.atan2(math.sin(start.yaw_rad + delta.yaw_rad), math.cos(start.yaw_rad + delta.yaw_rad))
    return Pose2D(start.x_m + c * delta.x_m - s * delta.y_m, start.y_m + s * delta.x_m + c * delta.y_m, yaw)
