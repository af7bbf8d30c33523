"""A minimal TensorBoard event-file writer (scalars only), with no TensorFlow or protobuf.

Event files are TFRecords: each record is ``length (u64) | masked crc32c(length) | data |
masked crc32c(data)``, the data an ``Event`` protocol buffer (wall_time = 1, step = 2,
file_version = 3, summary = 5 holding values with tag = 1 and simple_value = 2).
"""

from __future__ import annotations

import os
import socket
import struct
import time
from pathlib import Path


def _crc32c_table() -> list[int]:
    table = []
    for i in range(256):
        c = i
        for _ in range(8):
            c = (c >> 1) ^ 0x82F63B78 if c & 1 else c >> 1
        table.append(c)
    return table


_TABLE = _crc32c_table()


def crc32c(data: bytes) -> int:
    c = 0xFFFFFFFF
    for b in data:
        c = _TABLE[(c ^ b) & 0xFF] ^ (c >> 8)
    return c ^ 0xFFFFFFFF


def _masked(data: bytes) -> int:
    c = crc32c(data)
    return (((c >> 15) | (c << 17)) + 0xA282EAD8) & 0xFFFFFFFF


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        out.append(b | (0x80 if n else 0))
        if not n:
            return bytes(out)


def _field(number: int, wire: int) -> bytes:
    return _varint((number << 3) | wire)


def _bytes_field(number: int, data: bytes) -> bytes:
    return _field(number, 2) + _varint(len(data)) + data


def _event(step: int, *, version: str | None = None, scalars: dict | None = None) -> bytes:
    msg = _field(1, 1) + struct.pack("<d", time.time()) + _field(2, 0) + _varint(int(step))
    if version is not None:
        msg += _bytes_field(3, version.encode())
    if scalars:
        values = b"".join(
            _bytes_field(1, _bytes_field(1, tag.encode()) + _field(2, 5) + struct.pack("<f", v))
            for tag, v in scalars.items()
        )
        msg += _bytes_field(5, values)
    return msg


class SummaryWriter:
    """``SummaryWriter(logdir).scalars(step, {"tag": value})``; appends to one event file."""

    def __init__(self, logdir: str | os.PathLike[str]) -> None:
        self.dir = Path(logdir)
        self.dir.mkdir(parents=True, exist_ok=True)
        name = f"events.out.tfevents.{int(time.time())}.{socket.gethostname()}.{os.getpid()}"
        self.path = self.dir / name
        self._file = self.path.open("ab")
        self._write(_event(0, version="brain.Event:2"))

    def _write(self, data: bytes) -> None:
        header = struct.pack("<Q", len(data))
        self._file.write(header + struct.pack("<I", _masked(header)))
        self._file.write(data + struct.pack("<I", _masked(data)))

    def scalars(self, step: int, values: dict[str, float]) -> None:
        self._write(_event(step, scalars={k: float(v) for k, v in values.items()}))
        self._file.flush()

    def close(self) -> None:
        self._file.close()


def read_scalars(path: str | os.PathLike[str]) -> list[tuple[int, str, float]]:
    """(step, tag, value) of every scalar in an event file written by SummaryWriter (for tests)."""
    data = Path(path).read_bytes()
    out, i = [], 0
    while i < len(data):
        (length,) = struct.unpack_from("<Q", data, i)
        record = data[i + 12 : i + 12 + length]
        i += 12 + length + 4
        out.extend(_parse_event(record))
    return out


def _read_varint(b: bytes, i: int) -> tuple[int, int]:
    n, shift = 0, 0
    while True:
        c = b[i]
        i += 1
        n |= (c & 0x7F) << shift
        shift += 7
        if not c & 0x80:
            return n, i


def _fields(b: bytes) -> list[tuple[int, object]]:
    i, out = 0, []
    while i < len(b):
        key, i = _read_varint(b, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _read_varint(b, i)
        elif wire == 1:
            value, i = b[i : i + 8], i + 8
        elif wire == 5:
            value, i = b[i : i + 4], i + 4
        else:
            length, i = _read_varint(b, i)
            value, i = b[i : i + length], i + length
        out.append((number, value))
    return out


def _parse_event(record: bytes) -> list[tuple[int, str, float]]:
    fields = _fields(record)
    step = next((v for n, v in fields if n == 2), 0)
    out = []
    for n, summary in fields:
        if n != 5:
            continue
        for _, value in _fields(summary):
            parts = dict(_fields(value))
            out.append((step, parts[1].decode(), struct.unpack("<f", parts[2])[0]))
    return out
