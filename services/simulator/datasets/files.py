"""Reading dataset files safely: paths stay under the root, errors name the file.

Every name that comes from a file or a request (a map name, a split file) goes through
:func:`safe_name` before it becomes part of a path, so ``..``, absolute paths, separators and
URL-encoded escapes can never leave the dataset root.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from shared.errors import DatasetError, NotFound

_NAME = re.compile(r"^[A-Za-z0-9_\-][A-Za-z0-9_.\-]{0,127}$")


def safe_name(name: str) -> str:
    """A single path component made of ``[A-Za-z0-9_.-]`` not starting with a dot; else NotFound."""
    if not isinstance(name, str) or not _NAME.fullmatch(name) or ".." in name:
        raise NotFound(f"no such name: {name[:80]!r}")
    return name


def safe_child(root: Path, *parts: str) -> Path:
    """``root/part/...`` with each part checked by :func:`safe_name` and the result inside ``root``."""
    path = root
    for p in parts:
        path = path / safe_name(p)
    resolved_root = root.resolve()
    resolved = path.resolve()
    if resolved != resolved_root and resolved_root not in resolved.parents:
        raise NotFound(f"{'/'.join(parts)!r} is outside the dataset")
    return path


def rel(root: Path, path: Path) -> str:
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def read_json(path: Path, root: Path | None = None) -> Any:
    """Parsed JSON; a missing or malformed file is a :class:`DatasetError` naming it."""
    name = rel(root, path) if root else str(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise DatasetError(name, "file is missing") from None
    except OSError as exc:
        raise DatasetError(name, f"cannot read: {exc.strerror}") from None
    try:
        return json.loads(data)
    except UnicodeDecodeError:
        raise DatasetError(name, "not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise DatasetError(name, f"not valid JSON: {exc.msg} at line {exc.lineno} column {exc.colno}") from None


def read_image(path: Path, root: Path | None = None, *, unchanged: bool = False) -> NDArray[Any]:
    """An image decoded with OpenCV (RGB for colour images); unreadable data names the file."""
    name = rel(root, path) if root else str(path)
    try:
        data = np.fromfile(path, dtype=np.uint8)
    except FileNotFoundError:
        raise DatasetError(name, "file is missing") from None
    except OSError as exc:
        raise DatasetError(name, f"cannot read: {exc.strerror}") from None
    flags = cv2.IMREAD_UNCHANGED if unchanged else cv2.IMREAD_COLOR
    img = cv2.imdecode(data, flags) if data.size else None
    if img is None:
        raise DatasetError(name, f"not a readable {path.suffix.lstrip('.').upper() or 'image'} file")
    if not unchanged:
        img = cv2.cvtColor(img, cv2.COLOR_BGR2RGB)
    return np.asarray(img)


def png_size(path: Path, root: Path | None = None) -> tuple[int, int]:
    """(width, height) from a PNG's IHDR chunk, without decoding the image."""
    name = rel(root, path) if root else str(path)
    try:
        with path.open("rb") as fh:
            head = fh.read(24)
    except FileNotFoundError:
        raise DatasetError(name, "file is missing") from None
    except OSError as exc:
        raise DatasetError(name, f"cannot read: {exc.strerror}") from None
    if len(head) < 24 or head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise DatasetError(name, "not a readable PNG file")
    return int.from_bytes(head[16:20], "big"), int.from_bytes(head[20:24], "big")


def write_bytes(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(data)


def dump_json(data: Any) -> bytes:
    """Compact, key-order-preserving JSON: the same data always gives the same bytes."""
    return json.dumps(data, ensure_ascii=False, separators=(",", ":"), allow_nan=False).encode()
