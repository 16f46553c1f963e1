"""``make gpu-bench`` (reasoner part): hf backend decision latency on a real-size VLM with random weights.

Latency does not depend on the weights, so a LLaVA-class model is built from a real-size config
(CLIP ViT-L/14 at 336 px + a 1.3 B Llama-style decoder, 32 k byte-level BPE vocabulary) straight
on the GPU in bf16 (fp16 where bf16 is unsupported), saved with ``save_pretrained`` and loaded
through the backend's own code (``services.reasoner.hf``). One decision = a Navigate prompt from
the ``llm`` backend's templates with the SCM PNG and the camera JPEG, generated with and without
the reply grammar, at batch 1 and 8. Printed: p50/p99 latency per generate and per token, tokens
per decision. Random weights never choose EOS, so unconstrained rows run to ``--max-new-tokens``;
compare the per-token columns. Without CUDA it says so and exits 0; ``--cpu-smoke`` runs the same
code with the tiny test model on the CPU (a check of the script, and CPU overhead figures).

    .venv/bin/python -m services.reasoner.tools.hf_gpu_bench [--quick] [--cpu-smoke] [--json PATH]
"""

from __future__ import annotations

import argparse
import base64
import glob
import importlib
import io
import json
import math
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TRANSFORMERS_OFFLINE", "1")

BATCHES = (1, 8)
SPECIAL = ["<pad>", "<s>", "</s>", "<image>"]
CHAT_TEMPLATE = (
    "{% for m in messages %}<|{{ m['role'] }}|>\n"
    "{% if m['content'] is string %}{{ m['content'] }}{% else %}{% for p in m['content'] %}"
    "{% if p['type'] == 'image' %}<image>{% else %}{{ p['text'] }}{% endif %}{% endfor %}{% endif %}\n"
    "{% endfor %}{% if add_generation_prompt %}<|assistant|>\n{% endif %}"
)


def _say(*parts: object) -> None:
    sys.stdout.write(" ".join(str(p) for p in parts) + "\n")
    sys.stdout.flush()


def _tf() -> Any:
    return importlib.import_module("transformers")


def _corpus(limit: int = 12_000_000) -> list[str]:
    """Text to train a 32 k BPE on: the Python sources installed here (offline, always present)."""
    out, size = [], 0
    root = Path(importlib.import_module("transformers").__file__ or ".").parent.parent
    for path in sorted(glob.glob(str(root / "**" / "*.py"), recursive=True)):
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError):
            continue
        out.append(text)
        size += len(text)
        if size > limit:
            break
    return out


def save_full_size(out: Path, device: str) -> Path:
    """LLaVA-class: CLIP ViT-L/14-336 + a 24-layer 2048-wide decoder (about 1.6 B parameters)."""
    import torch
    from tokenizers import Tokenizer, decoders, models, pre_tokenizers, trainers

    tf = _tf()
    tk = Tokenizer(models.BPE())
    tk.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    tk.decoder = decoders.ByteLevel()
    trainer = trainers.BpeTrainer(
        vocab_size=32_000,
        special_tokens=SPECIAL,
        initial_alphabet=pre_tokenizers.ByteLevel.alphabet(),
        show_progress=False,
    )
    tk.train_from_iterator(_corpus(), trainer)
    tok = tf.PreTrainedTokenizerFast(
        tokenizer_object=tk,
        pad_token="<pad>",
        bos_token="<s>",
        eos_token="</s>",
        extra_special_tokens={"image_token": "<image>"},
    )
    processor = tf.LlavaProcessor(
        image_processor=tf.CLIPImageProcessorPil(size={"shortest_edge": 336}, crop_size={"height": 336, "width": 336}),
        tokenizer=tok,
        patch_size=14,
        vision_feature_select_strategy="default",
        num_additional_image_tokens=1,
        chat_template=CHAT_TEMPLATE,
    )
    config = tf.LlavaConfig(
        vision_config=tf.CLIPVisionConfig(
            hidden_size=1024,
            intermediate_size=4096,
            num_hidden_layers=24,
            num_attention_heads=16,
            image_size=336,
            patch_size=14,
            projection_dim=768,
        ),
        text_config=tf.LlamaConfig(
            vocab_size=len(tok),
            hidden_size=2048,
            intermediate_size=5632,
            num_hidden_layers=24,
            num_attention_heads=16,
            num_key_value_heads=16,
            max_position_embeddings=16384,
            pad_token_id=tok.pad_token_id,
            bos_token_id=tok.bos_token_id,
            eos_token_id=tok.eos_token_id,
        ),
        image_token_id=tok.convert_tokens_to_ids("<image>"),
        image_seq_length=(336 // 14) ** 2,
        vision_feature_select_strategy="default",
        vision_feature_layer=-2,
    )
    dtype = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    with torch.device(device):
        model = tf.LlavaForConditionalGeneration(config).to(dtype)
    model.generation_config.pad_token_id = tok.pad_token_id
    model.generation_config.eos_token_id = tok.eos_token_id
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out


def _image(fmt: str, side: int) -> str:
    import numpy as np
    from PIL import Image

    rng = np.random.default_rng(0)
    img = Image.fromarray(rng.integers(0, 255, (side, side, 3), dtype=np.uint8))
    buf = io.BytesIO()
    img.save(buf, format=fmt)
    return base64.b64encode(buf.getvalue()).decode()


def decision_messages() -> list[dict[str, Any]]:
    """A Navigate prompt exactly as the llm/hf backends build it, with the SCM PNG and camera JPEG."""
    from services.reasoner.llm import prompts
    from shared.schemas import BoundsModel, DecisionRequest, Landmark

    landmark = Landmark(name="One Stop", category="building", polygon=[(200, 200), (260, 200), (260, 240), (200, 240)])
    req = DecisionRequest.model_validate(
        {
            "episode_id": "ep-bench",
            "step": 0,
            "stage": "Navigate",
            "sub_goal": {"goal": "Navigate to One Stop", "strategy": "Navigate", "landmark": "One Stop"},
            "instruction": "The white car parked north of the One Stop building",
            "landmarks": [landmark.json_dict()],
            "map_bounds": BoundsModel(x_min=0, y_min=0, x_max=800, y_max=800).json_dict(),
            "pose": [30.0, 30.0, 55.0, math.pi / 2],
            "ground_level": 5.0,
            "rationale": {"distance_m": 240.0, "bearing_deg": 45.0, "compass": "northeast"},
            "scm_png_b64": _image("PNG", 512),
            "camera_jpeg_b64": _image("JPEG", 512),
        }
    )
    return prompts.decision_messages(req, "navigate", "v1", camera=True)


def _pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, max(0, math.ceil(q * len(ordered)) - 1))]


def bench(engine: Any, limits: Any, batches: tuple[int, ...], reps: int, max_new: int) -> list[dict[str, Any]]:
    from services.reasoner.hf.grammar import decoding_schema
    from services.reasoner.llm.replies import DecisionReply

    messages = decision_messages()
    schema = decoding_schema(DecisionReply, limits)
    rows = []
    for constrained in (False, True):
        for batch in batches:
            jobs = [engine.render(messages, schema if constrained else None) for _ in range(batch)]
            engine.generate(jobs, max_new_tokens=8)  # warm-up (kernels, grammar compile)
            latency, per_token, tokens = [], [], []
            for _ in range(reps):
                started = time.perf_counter()
                results = engine.generate(jobs, max_new_tokens=max_new)
                seconds = time.perf_counter() - started
                longest = max(r.completion_tokens for r in results)
                latency.append(seconds)
                per_token.append(seconds / max(1, longest))
                tokens.append(statistics.mean(r.completion_tokens for r in results))
            row = {
                "constrained": constrained,
                "batch": batch,
                "prompt_tokens": results[0].prompt_tokens,
                "tokens_per_decision": round(statistics.mean(tokens), 1),
                "p50_s": round(statistics.median(latency), 4),
                "p99_s": round(_pct(latency, 0.99), 4),
                "p50_ms_per_token": round(1000 * statistics.median(per_token), 3),
                "p99_ms_per_token": round(1000 * _pct(per_token, 0.99), 3),
            }
            rows.append(row)
            _say(
                f"  {'constrained  ' if constrained else 'unconstrained'} batch {batch:2d}: "
                f"p50 {row['p50_s']:.3f} s  p99 {row['p99_s']:.3f} s  "
                f"{row['p50_ms_per_token']:.2f} ms/token (p99 {row['p99_ms_per_token']:.2f})  "
                f"{row['tokens_per_decision']} tokens, prompt {row['prompt_tokens']}"
            )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="hf_gpu_bench", description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repetitions")
    parser.add_argument("--cpu-smoke", action="store_true", help="the tiny test model on the CPU")
    parser.add_argument("--max-new-tokens", type=int, default=192)
    parser.add_argument("--json", type=Path, help="also write the figures to this file")
    args = parser.parse_args(argv)

    import torch

    from services.reasoner.hf.engine import HfEngine
    from services.reasoner.hf.grammar import Limits
    from services.reasoner.hf.model import inspect_model_dir, load_model

    if not args.cpu_smoke and not torch.cuda.is_available():
        _say("hf gpu-bench: no CUDA device here (torch sees none); run it on a GPU machine. Nothing measured.")
        return 0
    device = "cpu" if args.cpu_smoke else "cuda"
    reps = 3 if args.quick or args.cpu_smoke else 20
    batches = (1, 2) if args.cpu_smoke else BATCHES
    started = time.perf_counter()
    report: dict[str, Any] = {
        "device": torch.cuda.get_device_name(0) if device == "cuda" else "cpu",
        "torch": torch.__version__,
    }
    _say(f"hf gpu-bench on {report['device']} (torch {torch.__version__})")
    with tempfile.TemporaryDirectory(prefix="geonav-hf-bench-") as tmp:
        torch.manual_seed(0)
        if args.cpu_smoke:
            from tests.support.tiny_vlm import build_tiny_vlm  # the test model; only for the smoke run

            model_dir = build_tiny_vlm(Path(tmp) / "model")
        else:
            model_dir = save_full_size(Path(tmp) / "model", device)
        loaded = load_model(inspect_model_dir(str(model_dir)), device, "auto")
        n = sum(p.numel() for p in loaded.model.parameters())
        report["params"] = n
        report["dtype"] = str(loaded.dtype)
        _say(f"LLaVA-class model, {n / 1e6:.1f} M parameters (random weights), {loaded.dtype}, on {device}")
        engine = HfEngine(loaded, max_new_tokens=args.max_new_tokens, temperature=0.0)
        limits = Limits(max_text=300, max_items=8, number_range=(0, 800))
        report["decisions"] = bench(engine, limits, batches, reps, args.max_new_tokens)
    report["wall_s"] = round(time.perf_counter() - started, 1)
    _say(f"hf gpu-bench done in {report['wall_s']} s")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
