"""Fixed-layout CDR: encode and decode many ROS 2 messages at once with numpy.

A franka_ros2 topic sends the same message layout every millisecond: the same frame id,
the same joint names, only numbers change. A ``Layout`` is one serialised template plus
the byte offsets of its numeric fields, so n messages are an (n, size) byte array whose
numeric columns are filled or read in one vectorised step. It is valid only while every
message has the template's static bytes; ``Layout.matches`` checks that, and the reader
falls back to a generic decoder when it fails.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np

CDR_LE_HEADER = b"\x00\x01\x00\x00"  # plain CDR, little-endian


@dataclass(frozen=True)
class Field:
    offset: int  # bytes from the start of the serialised message (header included)
    dtype: str
    count: int


@dataclass(frozen=True)
class Layout:
    template: bytes
    fields: dict[str, Field]

    @property
    def size(self) -> int:
        return len(self.template)

    def static_mask(self) -> np.ndarray:
        """True for bytes that must equal the template in every message."""
        mask = np.ones(self.size, dtype=bool)
        for f in self.fields.values():
            mask[f.offset : f.offset + np.dtype(f.dtype).itemsize * f.count] = False
        return mask

    def encode(self, columns: dict[str, np.ndarray]) -> np.ndarray:
        """(n, size) uint8 messages from arrays (n, count) per field."""
        n = len(next(iter(columns.values())))
        out = np.tile(np.frombuffer(self.template, dtype=np.uint8), (n, 1))
        for name, values in columns.items():
            f = self.fields[name]
            raw = np.ascontiguousarray(np.asarray(values).reshape(n, f.count), dtype=f.dtype).view(np.uint8)
            out[:, f.offset : f.offset + raw.shape[1]] = raw.reshape(n, -1)
        return out

    def matches(self, messages: np.ndarray) -> bool:
        mask = self.static_mask()
        template = np.frombuffer(self.template, dtype=np.uint8)
        return bool(np.all(messages[:, mask] == template[mask]))

    def decode(self, messages: np.ndarray) -> dict[str, np.ndarray]:
        """Arrays (n, count) per field from (n, size) uint8 messages of this layout."""
        out = {}
        for name, f in self.fields.items():
            width = np.dtype(f.dtype).itemsize * f.count
            raw = np.ascontiguousarray(messages[:, f.offset : f.offset + width])
            out[name] = raw.view(f.dtype).reshape(len(messages), f.count)
        return out


class _Writer:
    """A little-endian CDR serialiser that remembers where the numbers go."""

    def __init__(self):
        self.buf = bytearray(CDR_LE_HEADER)
        self.fields: dict[str, Field] = {}

    def _align(self, n: int) -> None:
        self.buf += b"\x00" * ((-(len(self.buf) - 4)) % n)  # alignment counts after the header

    def u32(self, value: int) -> None:
        self._align(4)
        self.buf += struct.pack("<I", value)

    def string(self, text: str) -> None:
        data = text.encode() + b"\x00"
        self.u32(len(data))
        self.buf += data

    def slot(self, name: str, dtype: str, count: int = 1) -> None:
        size = np.dtype(dtype).itemsize
        self._align(size)
        self.fields[name] = Field(len(self.buf), dtype, count)
        self.buf += b"\x00" * (size * count)

    def header(self, frame_id: str) -> None:
        self.slot("sec", "<i4")
        self.slot("nanosec", "<u4")
        self.string(frame_id)

    def layout(self) -> Layout:
        return Layout(bytes(self.buf), dict(self.fields))


def joint_state_layout(frame_id: str, names: list[str]) -> Layout:
    w = _Writer()
    w.header(frame_id)
    w.u32(len(names))
    for name in names:
        w.string(name)
    for array in ("position", "velocity", "effort"):
        w.u32(len(names))
        w.slot(array, "<f8", len(names))
    return w.layout()


def pose_stamped_layout(frame_id: str) -> Layout:
    w = _Writer()
    w.header(frame_id)
    w.slot("position", "<f8", 3)
    w.slot("orientation", "<f8", 4)
    return w.layout()


def wrench_stamped_layout(frame_id: str) -> Layout:
    w = _Writer()
    w.header(frame_id)
    w.slot("force", "<f8", 3)
    w.slot("torque", "<f8", 3)
    return w.layout()


def stamp_columns(stamp_ns: np.ndarray) -> dict[str, np.ndarray]:
    stamp_ns = np.asarray(stamp_ns, dtype=np.int64)
    return {"sec": stamp_ns // 1_000_000_000, "nanosec": stamp_ns % 1_000_000_000}


def stamps_ns(decoded: dict[str, np.ndarray]) -> np.ndarray:
    return decoded["sec"][:, 0].astype(np.int64) * 1_000_000_000 + decoded["nanosec"][:, 0].astype(np.int64)
