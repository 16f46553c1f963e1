"""One batched, optionally grammar-constrained ``generate`` over a loaded model (sync; run in a thread).

Prompts (:mod:`.chat`) are left-padded into one batch; each row has its own compiled grammar (or
none), enforced token by token by :class:`GrammarLogits` with xgrammar's bitmasks. Imports torch,
transformers and xgrammar: only loaded once a model is.
"""

from __future__ import annotations

import json
import time
from collections import OrderedDict
from collections.abc import Sequence
from typing import Any

import torch
import xgrammar as xgr
from transformers import LogitsProcessor

from services.reasoner.hf.chat import GenJob, GenResult, to_chat
from services.reasoner.hf.model import LoadedModel


class HfEngine:
    def __init__(self, loaded: LoadedModel, *, max_new_tokens: int, temperature: float) -> None:
        self.loaded = loaded
        self.max_new_tokens = max_new_tokens
        self.temperature = temperature
        model = loaded.model
        gen = model.generation_config
        eos = gen.eos_token_id if gen.eos_token_id is not None else loaded.tokenizer.eos_token_id
        self.stop_ids: list[int] = [int(e) for e in (eos if isinstance(eos, list) else [eos])]
        self.pad_id = int(loaded.tokenizer.pad_token_id)
        self.vocab_size = int(model.config.get_text_config().vocab_size)
        self.grammars = GrammarCache(loaded.tokenizer, self.vocab_size, self.stop_ids)

    def render(self, messages: Sequence[dict[str, Any]], schema: dict[str, Any] | None) -> GenJob:
        """Messages → a job (raises :class:`ImageRejected` for a bad image)."""
        chat, images = to_chat(messages)
        prompt = self.loaded.processor.apply_chat_template(chat, add_generation_prompt=True, tokenize=False)
        return GenJob(prompt=str(prompt), images=tuple(images), schema=schema)

    def generate(self, jobs: Sequence[GenJob], *, max_new_tokens: int | None = None) -> list[GenResult]:
        started = time.perf_counter()
        loaded = self.loaded
        images = [img for job in jobs for img in job.images]
        inputs = loaded.processor(
            text=[job.prompt for job in jobs], images=images or None, padding=True, return_tensors="pt"
        )
        inputs = {k: (v.to(loaded.device) if hasattr(v, "to") else v) for k, v in inputs.items()}
        if "pixel_values" in inputs and inputs["pixel_values"].is_floating_point():
            inputs["pixel_values"] = inputs["pixel_values"].to(loaded.dtype)
        grammars = [self.grammars.get(job.schema) if job.schema is not None else None for job in jobs]
        processors = [GrammarLogits(grammars, self.vocab_size)] if any(g is not None for g in grammars) else []
        sample = self.temperature > 0
        with torch.inference_mode():
            out = loaded.model.generate(
                **inputs,
                max_new_tokens=max_new_tokens or self.max_new_tokens,
                do_sample=sample,
                temperature=self.temperature if sample else None,
                top_p=None,
                top_k=None,
                eos_token_id=self.stop_ids,
                pad_token_id=self.pad_id,
                logits_processor=processors,
            )
        prompt_len = int(inputs["input_ids"].shape[1])
        mask = inputs["attention_mask"]
        seconds = time.perf_counter() - started
        results = []
        for row in range(len(jobs)):
            new = out[row, prompt_len:].tolist()
            stop_at = next((i for i, t in enumerate(new) if t in self.stop_ids), None)
            kept = new if stop_at is None else new[:stop_at]
            results.append(
                GenResult(
                    text=loaded.tokenizer.decode(kept, skip_special_tokens=True),
                    prompt_tokens=int(mask[row].sum()),
                    completion_tokens=len(kept) + (0 if stop_at is None else 1),
                    finish="length" if stop_at is None else "stop",
                    seconds=seconds,
                    batch_size=len(jobs),
                )
            )
        return results


class GrammarCache:
    """Compiled grammars by schema (xgrammar compiles one in a few ms; a map's bounds make a new one)."""

    def __init__(self, tokenizer: Any, vocab_size: int, stop_token_ids: list[int], size: int = 256) -> None:
        info = xgr.TokenizerInfo.from_huggingface(tokenizer, vocab_size=vocab_size, stop_token_ids=stop_token_ids)
        self.vocab_size = vocab_size
        self._compiler = xgr.GrammarCompiler(info, cache_enabled=False)
        self._cache: OrderedDict[str, xgr.CompiledGrammar] = OrderedDict()
        self._size = size

    def get(self, schema: dict[str, Any]) -> xgr.CompiledGrammar:
        key = json.dumps(schema, sort_keys=True, separators=(",", ":"))
        hit = self._cache.get(key)
        if hit is not None:
            self._cache.move_to_end(key)
            return hit
        compiled = self._compiler.compile_json_schema(
            json.dumps(schema), any_whitespace=False, separators=(",", ":"), strict_mode=True
        )
        self._cache[key] = compiled
        if len(self._cache) > self._size:
            self._cache.popitem(last=False)
        return compiled


class GrammarLogits(LogitsProcessor):  # type: ignore[misc]
    """One grammar matcher per batch row (``None``: that row decodes unconstrained).

    Called once per generated token: the previous step's token is fed to each live matcher, then
    every token the grammar forbids next gets ``-inf``. A row whose matcher has accepted a stop
    token is left alone (``generate`` pads it from then on).
    """

    def __init__(self, grammars: list[xgr.CompiledGrammar | None], vocab_size: int) -> None:
        self.matchers = [xgr.GrammarMatcher(g) if g is not None else None for g in grammars]
        self.bitmask = xgr.allocate_token_bitmask(len(grammars), vocab_size)
        self._started = False

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        if self._started:
            last = input_ids[:, -1].tolist()
            for i, m in enumerate(self.matchers):
                if m is not None and not m.is_terminated() and not m.accept_token(last[i]):
                    raise RuntimeError(f"row {i}: token {last[i]} rejected by its grammar")
        self._started = True
        rows = [i for i, m in enumerate(self.matchers) if m is not None and not m.is_terminated()]
        for i in rows:
            matcher = self.matchers[i]
            assert matcher is not None
            matcher.fill_next_token_bitmask(self.bitmask, i)
        if rows:
            mask = self.bitmask.to(scores.device, non_blocking=True)
            xgr.apply_token_bitmask_inplace(scores, mask, indices=rows)
        return scores
