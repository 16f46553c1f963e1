"""Frame encoding and the observation payload layout on the bus.

Payload = ``u32 big-endian header length | ObservationHeader JSON | frame bytes``. ``raw`` frames are
N×N×3 uint8 RGB bytes (zero encode cost through Zenoh's shared memory on one host); ``jpeg``/``png``
are for links where bandwidth matters. Decoding validates size, dtype and encoding so a bad frame is
an :class:`InvalidInput` for that frame, never a dead worker.
"""

from __future__ import annotations

import struct

import cv2
import numpy as np
from numpy.typing import NDArray
from pydantic import ValidationError

from shared.errors import InvalidInput
from shared.schemas.observation import FrameEncoding, ObservationHeader

_LEN = struct.Struct(">I")
MAX_HEADER_BYTES = 64 * 1024

RGBImage = NDArray[np.uint8]


def encode_frame(rgb: RGBImage, encoding: FrameEncoding, *, jpeg_quality: int = 90) -> bytes:
    """RGB uint8 image → bytes in the given encoding."""
    if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
        raise InvalidInput(f"frame must be H×W×3 uint8, got {rgb.dtype} {rgb.shape}")
    if encoding is FrameEncoding.RAW:
        return np.ascontiguousarray(rgb).tobytes()
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if encoding is FrameEncoding.JPEG:
        ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    else:
        ok, buf = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise InvalidInput(f"could not encode frame as {encoding}")
    return bytes(buf.tobytes())


def decode_frame(data: bytes | memoryview, encoding: FrameEncoding, size: int) -> RGBImage:
    """Bytes → N×N×3 uint8 RGB, checking the size promised by the header."""
    if encoding is FrameEncoding.RAW:
        expected = size * size * 3
        if len(data) != expected:
            raise InvalidInput(f"raw frame has {len(data)} bytes, expected {expected} for {size}×{size}×3")
        return np.frombuffer(data, dtype=np.uint8).reshape(size, size, 3)
    buf = np.frombuffer(data, dtype=np.uint8)
    bgr = cv2.imdecode(buf, cv2.IMREAD_COLOR) if len(buf) else None
    if bgr is None:
        raise InvalidInput(f"frame is not a valid {encoding.value} image")
    if bgr.shape[:2] != (size, size):
        raise InvalidInput(f"frame is {bgr.shape[1]}×{bgr.shape[0]}, header says {size}×{size}")
    rgb: RGBImage = np.asarray(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB), dtype=np.uint8)
    return rgb


def pack_observation(header: ObservationHeader, frame: bytes) -> bytes:
    h = header.to_bytes()
    return _LEN.pack(len(h)) + h + frame


def unpack_observation(payload: bytes | memoryview) -> tuple[ObservationHeader, memoryview]:
    """Split a payload into its validated header and the frame bytes (not decoded)."""
    mv = memoryview(payload)
    if len(mv) < _LEN.size:
        raise InvalidInput("observation payload is shorter than its length prefix")
    (n,) = _LEN.unpack_from(mv)
    if n > MAX_HEADER_BYTES or _LEN.size + n > len(mv):
        raise InvalidInput(f"observation header length {n} is out of range")
    try:
        header = ObservationHeader.model_validate_json(bytes(mv[_LEN.size : _LEN.size + n]))
    except ValidationError as exc:
        raise InvalidInput(f"bad observation header: {exc.errors()[0]['msg']}") from None
    return header, mv[_LEN.size + n :]
