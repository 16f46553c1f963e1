"""Chat messages for a local model: OpenAI-style parts → the processor's parts and decoded images.

Text parts stay text; each ``data:`` image URL (the SCM PNG, the camera JPEG) is decoded with
Pillow, bounded in bytes and pixels, and becomes an ``{"type": "image"}`` part, so the model's own
processor renders the chat template and turns the images into pixel values. No torch here.
"""

from __future__ import annotations

import base64
import binascii
import io
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

MAX_IMAGE_BYTES = 16_000_000
MAX_IMAGE_SIDE = 8192
DATA_URL_PREFIXES = ("data:image/png;base64,", "data:image/jpeg;base64,", "data:image/jpg;base64,")


class ImageRejected(ValueError):
    """An image part that cannot be decoded or is out of bounds; the message says which and why."""


@dataclass(frozen=True)
class GenJob:
    prompt: str  # the rendered chat template
    images: tuple[Any, ...]  # PIL images, in the order of the prompt's image tokens
    schema: dict[str, Any] | None  # None: unconstrained


@dataclass(frozen=True)
class GenResult:
    text: str
    prompt_tokens: int
    completion_tokens: int
    finish: Literal["stop", "length"]
    seconds: float = 0.0
    batch_size: int = 1
    extra: dict[str, Any] = field(default_factory=dict)


def decode_image(url: str) -> Any:
    from PIL import Image, UnidentifiedImageError

    prefix = next((p for p in DATA_URL_PREFIXES if url.startswith(p)), None)
    if prefix is None:
        raise ImageRejected("only data:image/png or data:image/jpeg base64 URLs are accepted")
    try:
        raw = base64.b64decode(url[len(prefix) :], validate=True)
    except (binascii.Error, ValueError):
        raise ImageRejected("image is not valid base64") from None
    if len(raw) > MAX_IMAGE_BYTES:
        raise ImageRejected(f"image is {len(raw)} bytes (limit {MAX_IMAGE_BYTES})")
    try:
        with Image.open(io.BytesIO(raw)) as img:
            if max(img.size) > MAX_IMAGE_SIDE or min(img.size) < 1:
                raise ImageRejected(f"image is {img.size[0]}x{img.size[1]} (sides 1..{MAX_IMAGE_SIDE})")
            return img.convert("RGB")
    except (UnidentifiedImageError, OSError, Image.DecompressionBombError) as exc:
        raise ImageRejected(f"image cannot be decoded ({type(exc).__name__})") from None


def to_chat(messages: Sequence[dict[str, Any]]) -> tuple[list[dict[str, Any]], list[Any]]:
    """OpenAI chat messages → (the processor's chat messages, the decoded images in order)."""
    chat: list[dict[str, Any]] = []
    images: list[Any] = []
    for m in messages:
        content = m.get("content")
        parts: list[dict[str, Any]] = []
        if isinstance(content, str):
            parts.append({"type": "text", "text": content})
        elif isinstance(content, list):
            for p in content:
                if p.get("type") == "text":
                    parts.append({"type": "text", "text": str(p.get("text", ""))})
                elif p.get("type") == "image_url":
                    images.append(decode_image(str((p.get("image_url") or {}).get("url", ""))))
                    parts.append({"type": "image"})
        chat.append({"role": str(m.get("role", "user")), "content": parts})
    return chat, images
