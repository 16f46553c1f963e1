"""Loading Grounding DINO and SAM from local Hugging Face directories, offline.

A directory must hold ``config.json``, weights (``model.safetensors``, ``pytorch_model.bin`` or a
sharded index) and a processor config (``preprocessor_config.json`` or ``processor_config.json``);
Grounding DINO also needs its tokenizer (``tokenizer.json`` or ``vocab.txt``). Anything missing is
a :class:`ConfigError` naming the path, raised before any model is built. The image processors are
the ``*ImageProcessorPil`` classes: the default torchvision-backed ones cannot be used with the
installed torch. Library errors are translated here, at the boundary.
"""

from __future__ import annotations

import importlib
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shared.errors import ConfigError


def _transformers() -> Any:
    """transformers as an untyped module: its own annotations do not survive mypy --strict."""
    return importlib.import_module("transformers")


log = logging.getLogger("geonav.perception.models")

_WEIGHTS = ("model.safetensors", "pytorch_model.bin", "model.safetensors.index.json", "pytorch_model.bin.index.json")
_PROCESSOR = ("preprocessor_config.json", "processor_config.json")
_TOKENIZER = ("tokenizer.json", "vocab.txt")


def check_model_dir(path: Path | None, what: str, setting: str, *, tokenizer: bool = False) -> Path:
    """The directory, or a ConfigError that names the path and what is missing."""
    if path is None:
        raise ConfigError(f"{what}: no model directory configured (set {setting})")
    if not path.is_dir():
        raise ConfigError(f"{what}: model directory {path} does not exist ({setting})")
    required: list[tuple[str, tuple[str, ...]]] = [
        ("config.json", ("config.json",)),
        ("weights", _WEIGHTS),
        ("a processor config", _PROCESSOR),
    ]
    if tokenizer:
        required.append(("a tokenizer", _TOKENIZER))
    for name, options in required:
        if not any((path / f).is_file() for f in options):
            raise ConfigError(f"{what}: model directory {path} is incomplete: {name} missing ({' or '.join(options)})")
    return path


@dataclass
class GroundingDinoBundle:
    model: Any
    image_processor: Any
    tokenizer: Any


@dataclass
class SamBundle:
    model: Any
    image_processor: Any


def _translate(what: str, path: Path, exc: Exception) -> ConfigError:
    return ConfigError(f"{what}: cannot load {path}: {type(exc).__name__}: {str(exc)[:300]}")


def load_grounding_dino(path: Path, device: str, dtype: Any) -> GroundingDinoBundle:
    tf = _transformers()

    try:
        model = tf.GroundingDinoForObjectDetection.from_pretrained(str(path), local_files_only=True)
        image_processor = tf.GroundingDinoImageProcessorPil.from_pretrained(str(path), local_files_only=True)
        tokenizer = tf.AutoTokenizer.from_pretrained(str(path), local_files_only=True)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise _translate("Grounding DINO", path, exc) from exc
    model = model.to(device=device, dtype=dtype).eval()
    log.info("Grounding DINO from %s on %s (%s)", path, device, dtype)
    return GroundingDinoBundle(model, image_processor, tokenizer)


def load_sam(path: Path, device: str, dtype: Any) -> SamBundle:
    tf = _transformers()

    try:
        model = tf.SamModel.from_pretrained(str(path), local_files_only=True)
        image_processor = tf.SamImageProcessorPil.from_pretrained(str(path), local_files_only=True)
    except (OSError, ValueError, KeyError, RuntimeError) as exc:
        raise _translate("SAM", path, exc) from exc
    model = model.to(device=device, dtype=dtype).eval()
    log.info("SAM from %s on %s (%s)", path, device, dtype)
    return SamBundle(model, image_processor)
