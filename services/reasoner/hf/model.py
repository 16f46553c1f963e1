"""A local multimodal chat model: checked on disk, then loaded with ``from_pretrained`` offline.

:func:`inspect_model_dir` reads only small JSON files (no torch), so a misconfigured directory is
a one-line start-up error: missing, not an image-text-to-text architecture, or no chat template.
:func:`load_model` does the heavy part (``AutoProcessor`` + ``AutoModelForImageTextToText``) on
the chosen device and dtype: CUDA in bf16 (fp16 where bf16 is unsupported) when present, fp32 on
the CPU, unless ``hf_dtype`` says otherwise. Nothing is ever downloaded (``local_files_only``).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shared.errors import ConfigError

CHAT_TEMPLATE_FILES = ("chat_template.jinja", "chat_template.json")
TEMPLATE_CONFIGS = ("processor_config.json", "tokenizer_config.json", "preprocessor_config.json")


class HfModelError(ConfigError):
    """The model directory cannot serve the hf backend; the message says what to fix."""

    code = "hf_model_error"


@dataclass(frozen=True)
class ModelInfo:
    path: Path
    model_type: str
    architectures: tuple[str, ...]


@dataclass
class LoadedModel:
    info: ModelInfo
    processor: Any
    model: Any
    device: str
    dtype: Any  # torch.dtype

    @property
    def tokenizer(self) -> Any:
        return self.processor.tokenizer


def _read_json(path: Path) -> dict[str, Any]:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise HfModelError(f"{path} is not readable JSON ({exc})") from None
    if not isinstance(data, dict):
        raise HfModelError(f"{path} is not a JSON object")
    return data


def image_text_types() -> frozenset[str]:
    from transformers.models.auto.modeling_auto import MODEL_FOR_IMAGE_TEXT_TO_TEXT_MAPPING_NAMES

    return frozenset(MODEL_FOR_IMAGE_TEXT_TO_TEXT_MAPPING_NAMES)


def has_chat_template(path: Path) -> bool:
    if any((path / name).is_file() for name in CHAT_TEMPLATE_FILES):
        return True
    for name in TEMPLATE_CONFIGS:
        file = path / name
        if file.is_file() and _read_json(file).get("chat_template"):
            return True
    return False


def inspect_model_dir(model_dir: str | None) -> ModelInfo:
    """The directory's model type, or :class:`HfModelError` saying why it cannot be served."""
    if not model_dir:
        raise HfModelError("no model directory configured (set GEONAV_REASONER_HF_MODEL_DIR)")
    path = Path(model_dir).expanduser()
    if not path.is_dir():
        raise HfModelError(f"model directory {path} does not exist (GEONAV_REASONER_HF_MODEL_DIR)")
    config_file = path / "config.json"
    if not config_file.is_file():
        raise HfModelError(f"{path} has no config.json: not a from_pretrained model directory")
    config = _read_json(config_file)
    model_type = str(config.get("model_type", ""))
    known = image_text_types()
    if model_type not in known:
        raise HfModelError(
            f"{path}: model type {model_type or '(none)'!r} is not an image-text-to-text architecture "
            f"(AutoModelForImageTextToText serves e.g. llava, qwen2_vl, qwen2_5_vl, idefics3, gemma3)"
        )
    if not has_chat_template(path):
        raise HfModelError(
            f"{path} has no chat template (chat_template.jinja, or chat_template in the processor or "
            "tokenizer config): the prompts cannot be rendered for this model"
        )
    archs = config.get("architectures") or []
    return ModelInfo(path=path, model_type=model_type, architectures=tuple(str(a) for a in archs))


def pick_device(setting: str) -> tuple[str, str | None]:
    """(device, why not usable): ``auto`` is CUDA when present else CPU; ``cuda*`` requires CUDA."""
    import torch

    if setting == "auto":
        return ("cuda" if torch.cuda.is_available() else "cpu"), None
    if setting.startswith("cuda") and not torch.cuda.is_available():
        return setting, f"CUDA required (GEONAV_REASONER_HF_DEVICE={setting}) but torch sees no CUDA device"
    return setting, None


def pick_dtype(setting: str, device: str) -> Any:
    import torch

    if setting != "auto":
        return getattr(torch, setting)
    if device.startswith("cuda"):
        return torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    return torch.float32


def load_model(info: ModelInfo, device: str, dtype_setting: str) -> LoadedModel:
    """Processor and model from the directory, on ``device``, in eval mode."""
    from transformers import AutoModelForImageTextToText, AutoProcessor

    dtype = pick_dtype(dtype_setting, device)
    try:
        processor: Any = AutoProcessor.from_pretrained(str(info.path), local_files_only=True)  # type: ignore[no-untyped-call]
        model: Any = AutoModelForImageTextToText.from_pretrained(str(info.path), dtype=dtype, local_files_only=True)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise HfModelError(f"{info.path}: from_pretrained failed: {type(exc).__name__}: {exc}"[:600]) from None
    tokenizer = getattr(processor, "tokenizer", None)
    if tokenizer is None or getattr(processor, "image_processor", None) is None:
        raise HfModelError(f"{info.path}: the processor has no tokenizer or no image processor")
    if getattr(processor, "chat_template", None) is None and getattr(tokenizer, "chat_template", None) is None:
        raise HfModelError(f"{info.path} has no chat template")
    tokenizer.padding_side = "left"  # decoder-only batches: prompts end where generation starts
    if tokenizer.pad_token_id is None:
        tokenizer.pad_token = tokenizer.eos_token
    return LoadedModel(info=info, processor=processor, model=model.to(device).eval(), device=device, dtype=dtype)
