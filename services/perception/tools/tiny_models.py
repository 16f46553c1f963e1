"""Tiny random Grounding DINO and SAM checkpoints built offline, in the Hugging Face layout.

Tests and the CPU smoke run of the GPU benchmark save these with ``save_pretrained`` and load them
through the same code path as real weights (``services.perception.backends.hf_models``). The
tokenizer is a WordPiece vocabulary written to disk; note that transformers 5 takes ``vocab=``
(``vocab_file=`` is silently ignored and maps every word to ``[UNK]``).
"""

from __future__ import annotations

import importlib
from pathlib import Path
from typing import Any

from services.perception.phrases import DEFAULT_LABELS


def _transformers() -> Any:
    """transformers as an untyped module: its own annotations do not survive mypy --strict."""
    return importlib.import_module("transformers")


_SPECIAL = ["[PAD]", "[UNK]", "[CLS]", "[SEP]", "[MASK]"]
_WORDS = [
    ".",
    "a",
    "the",
    "car",
    "van",
    "truck",
    "building",
    "roof",
    "parking",
    "lot",
    "road",
    "grass",
    "tree",
    "white",
    "black",
    "gray",
    "silver",
    "red",
    "dark",
    "blue",
    "green",
    "yellow",
    "brown",
]


def vocabulary() -> list[str]:
    words = dict.fromkeys(_WORDS + [w for label in DEFAULT_LABELS for w in label.split()])
    return _SPECIAL + list(words)


def save_tiny_gdino(out: Path, image_size: int = 512) -> Path:
    """A ~1 M-parameter Grounding DINO with its processor, saved under ``out``."""
    tf = _transformers()

    out.mkdir(parents=True, exist_ok=True)
    vocab_path = out / "vocab.txt"
    vocab = vocabulary()
    vocab_path.write_text("\n".join(vocab) + "\n")
    tokenizer = tf.BertTokenizerFast(vocab=str(vocab_path), do_lower_case=True)
    config = tf.GroundingDinoConfig(
        backbone_config=tf.SwinConfig(
            image_size=image_size,
            embed_dim=16,
            depths=[1, 1, 1, 1],
            num_heads=[1, 1, 2, 2],
            out_features=["stage2", "stage3", "stage4"],
        ),
        text_config=tf.BertConfig(
            vocab_size=len(vocab), hidden_size=32, num_hidden_layers=1, num_attention_heads=2, intermediate_size=64
        ),
        d_model=32,
        num_queries=30,
        encoder_layers=1,
        decoder_layers=2,
        encoder_ffn_dim=64,
        decoder_ffn_dim=64,
        encoder_attention_heads=2,
        decoder_attention_heads=2,
        encoder_n_points=2,
        decoder_n_points=2,
        max_text_len=32,
        disable_custom_kernels=True,
    )
    model = tf.GroundingDinoForObjectDetection(config)
    processor = tf.GroundingDinoProcessor(
        image_processor=tf.GroundingDinoImageProcessorPil(
            size={"shortest_edge": image_size, "longest_edge": image_size}
        ),
        tokenizer=tokenizer,
    )
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out


def save_tiny_sam(out: Path, image_size: int = 512) -> Path:
    """A ~130 k-parameter SAM with its processor, saved under ``out``."""
    tf = _transformers()

    out.mkdir(parents=True, exist_ok=True)
    config = tf.SamConfig(
        vision_config=tf.SamVisionConfig(
            hidden_size=32,
            output_channels=32,
            num_hidden_layers=2,
            num_attention_heads=2,
            image_size=image_size,
            patch_size=16,
            window_size=8,
            global_attn_indexes=[1],
            mlp_dim=64,
            num_pos_feats=16,
        ),
        prompt_encoder_config=tf.SamPromptEncoderConfig(
            hidden_size=32, image_size=image_size, patch_size=16, mask_input_channels=4
        ),
        mask_decoder_config=tf.SamMaskDecoderConfig(
            hidden_size=32, mlp_dim=64, num_hidden_layers=2, num_attention_heads=2, iou_head_hidden_dim=32
        ),
    )
    model = tf.SamModel(config)
    processor = tf.SamProcessor(
        image_processor=tf.SamImageProcessorPil(
            size={"longest_edge": image_size}, pad_size={"height": image_size, "width": image_size}
        )
    )
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out
