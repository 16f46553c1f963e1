"""``make gpu-bench``'s reasoner part: on a machine without CUDA it says so and exits 0."""

from __future__ import annotations

import pytest

from services.reasoner.tools import hf_gpu_bench


def test_without_cuda_it_exits_0_with_a_note(capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA: the bench would run")
    assert hf_gpu_bench.main([]) == 0
    assert "no CUDA device here" in capsys.readouterr().out


def test_the_decision_prompt_is_the_backends_own_with_both_images():
    messages = hf_gpu_bench.decision_messages()
    parts = messages[-1]["content"]
    assert [p["type"] for p in parts] == ["text", "image_url", "image_url"]
    assert "Navigate" in messages[0]["content"] or "Navigate" in parts[0]["text"]
