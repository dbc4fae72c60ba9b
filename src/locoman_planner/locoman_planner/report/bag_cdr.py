"""CDR (XCDR1, little endian) encoders for the two messages a bag has thousands of:
sensor_msgs/msg/JointState and tf2_msgs/msg/TFMessage. mcap_ros2's generic encoder walks
the definition field by field and takes about 85 % of a bag's write time; these write the
same bytes (a test compares them) in a fraction of it. Padding bytes are zero.
"""

from __future__ import annotations

import struct

import numpy as np

_HEADER = b"\x00\x01\x00\x00"  # CDR_LE encapsulation, options 0
_U32 = struct.Struct("<I")
_STAMP = struct.Struct("<iI")


class _Buffer:
    def __init__(self) -> None:
        self.data = bytearray(_HEADER)

    def align(self, size: int) -> None:
        # alignment counts from the end of the encapsulation header
        self.data += b"\x00" * (-(len(self.data) - 4) % size)

    def u32(self, value: int) -> None:
        self.align(4)
        self.data += _U32.pack(value)

    def string(self, text: bytes) -> None:
        self.u32(len(text) + 1)
        self.data += text
        self.data += b"\x00"

    def stamp(self, ns: int) -> None:
        self.align(4)
        self.data += _STAMP.pack(ns // 10 ** 9, ns % 10 ** 9)

    def doubles(self, values: np.ndarray) -> None:
        self.u32(len(values))
        if len(values):
            self.align(8)
            self.data += np.ascontiguousarray(values, dtype="<f8").tobytes()


def joint_state(ns: int, names: list[bytes], position: np.ndarray, velocity: np.ndarray,
                effort: np.ndarray, frame_id: bytes = b"") -> bytes:
    """A JointState stamped ``ns`` (ns of bag time); names UTF-8 encoded."""
    out = _Buffer()
    out.stamp(ns)
    out.string(frame_id)
    out.u32(len(names))
    for name in names:
        out.string(name)
    out.doubles(position)
    out.doubles(velocity)
    out.doubles(effort)
    return bytes(out.data)


class TfEncoder:
    """TFMessages of one fixed list of (parent, child) frames: the layout (strings,
    padding) is the same in every message, so it is laid out once and each message only
    fills in its stamps and poses."""

    def __init__(self, frames: list[tuple[bytes, bytes]]) -> None:
        out = _Buffer()
        out.u32(len(frames))
        stamps, poses = [], []
        for parent, child in frames:
            out.align(4)
            stamps.append(len(out.data))
            out.data += bytes(8)
            out.string(parent)
            out.string(child)
            out.align(8)
            poses.append(len(out.data))
            out.data += bytes(56)
        self.template = np.frombuffer(bytes(out.data), dtype=np.uint8)
        self._stamp_at = (np.array(stamps)[:, None] + np.arange(8)).ravel()
        self._pose_at = (np.array(poses)[:, None] + np.arange(56)).ravel()
        self._count = len(frames)

    def encode(self, ns: int, poses: np.ndarray) -> bytes:
        """The message with every transform stamped ``ns`` (ns of bag time); ``poses``
        (frames, 7): x, y, z, qx, qy, qz, qw."""
        data = self.template.copy()
        stamp = np.frombuffer(_STAMP.pack(ns // 10 ** 9, ns % 10 ** 9), dtype=np.uint8)
        data[self._stamp_at] = np.tile(stamp, self._count)
        data[self._pose_at] = np.frombuffer(
            np.ascontiguousarray(poses, dtype="<f8").tobytes(), dtype=np.uint8)
        return data.tobytes()
