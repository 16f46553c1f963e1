"""A tiny random LLaVA-class chat model, built in code and saved with ``save_pretrained`` (offline).

Byte-level BPE tokenizer trained in-process on the replies' vocabulary (any text encodes), a CLIP
vision tower and a Llama text model of a few layers (about 70 k parameters), the Pil CLIP image
processor (no torchvision), and a small chat template. Builds in well under a second once
transformers is imported. ``broken=`` writes a directory the hf backend must refuse.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from shared.schemas.actions import Action
from shared.schemas.query import OpMethod
from shared.schemas.vocab import Color, ObjectClass, Relation

SPECIAL = ["<pad>", "<s>", "</s>", "<image>"]
IMAGE_SIDE = 28
PATCH = 14
CHAT_TEMPLATE = (
    "{% for m in messages %}<|{{ m['role'] }}|>\n"
    "{% if m['content'] is string %}{{ m['content'] }}{% else %}{% for p in m['content'] %}"
    "{% if p['type'] == 'image' %}<image>{% else %}{{ p['text'] }}{% endif %}{% endfor %}{% endif %}\n"
    "{% endfor %}{% if add_generation_prompt %}<|assistant|>\n{% endif %}"
)

Broken = Literal["no_chat_template", "wrong_architecture"]


def _corpus() -> list[str]:
    words = [
        *(a.value for a in Action),
        *(m.value for m in OpMethod),
        *(c.value for c in Color),
        *(o.value for o in ObjectClass),
        *(r.value for r in Relation),
        "reasoning",
        "actions",
        "waypoint",
        "stage_done",
        "summary",
        "sub_goals",
        "chain",
        "method",
        "args",
        "Navigate",
        "Search",
        "Localize",
    ]
    sample = '{"reasoning":"north","actions":["north","east"],"waypoint":null,"stage_done":false}'
    return [sample] * 10 + [json.dumps(w) for w in words] * 3


def build_tiny_vlm(out: Path, *, seed: int = 0, broken: Broken | None = None) -> Path:
    """Write the model to ``out`` (created) and return it."""
    import torch
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers
    from transformers import (
        CLIPImageProcessorPil,
        CLIPVisionConfig,
        LlamaConfig,
        LlavaConfig,
        LlavaForConditionalGeneration,
        LlavaProcessor,
        PreTrainedTokenizerFast,
    )

    out.mkdir(parents=True, exist_ok=True)
    tk = Tokenizer(models.BPE())
    tk.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tk.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=700,
        special_tokens=SPECIAL,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tk.train_from_iterator(_corpus(), trainer)
    tok = PreTrainedTokenizerFast(
        tokenizer_object=tk,
        pad_token="<pad>",
        bos_token="<s>",
        eos_token="</s>",
        extra_special_tokens={"image_token": "<image>"},
    )
    image_processor = CLIPImageProcessorPil(
        size={"shortest_edge": IMAGE_SIDE}, crop_size={"height": IMAGE_SIDE, "width": IMAGE_SIDE}
    )
    processor = LlavaProcessor(
        image_processor=image_processor,
        tokenizer=tok,
        patch_size=PATCH,
        vision_feature_select_strategy="default",
        num_additional_image_tokens=1,
        chat_template=None if broken == "no_chat_template" else CHAT_TEMPLATE,
    )
    config = LlavaConfig(
        vision_config=CLIPVisionConfig(
            hidden_size=32,
            intermediate_size=64,
            num_hidden_layers=1,
            num_attention_heads=2,
            image_size=IMAGE_SIDE,
            patch_size=PATCH,
            projection_dim=32,
        ),
        text_config=LlamaConfig(
            vocab_size=len(tok),
            hidden_size=32,
            intermediate_size=64,
            num_hidden_layers=2,
            num_attention_heads=2,
            num_key_value_heads=1,
            max_position_embeddings=16384,
            pad_token_id=tok.pad_token_id,
            bos_token_id=tok.bos_token_id,
            eos_token_id=tok.eos_token_id,
        ),
        image_token_id=tok.convert_tokens_to_ids("<image>"),  # type: ignore[call-arg]
        image_seq_length=(IMAGE_SIDE // PATCH) ** 2,
        vision_feature_select_strategy="default",
        vision_feature_layer=-1,
    )
    torch.manual_seed(seed)
    model = LlavaForConditionalGeneration(config)
    model.generation_config.pad_token_id = tok.pad_token_id
    model.generation_config.eos_token_id = tok.eos_token_id
    model.save_pretrained(out)
    processor.save_pretrained(out)
    if broken == "wrong_architecture":
        cfg = json.loads((out / "config.json").read_text())
        (out / "config.json").write_text(json.dumps({**cfg, "model_type": "bert", "architectures": ["BertModel"]}))
    return out
