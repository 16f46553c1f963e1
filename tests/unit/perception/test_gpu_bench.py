"""The GPU benchmark script on a machine without CUDA."""

from __future__ import annotations

import pytest

from services.perception.tools import gpu_bench


def test_without_cuda_it_says_so_and_exits_0(capsys):
    import torch

    if torch.cuda.is_available():
        pytest.skip("this machine has CUDA: the no-CUDA path is not reachable")
    assert gpu_bench.main([]) == 0
    assert "no CUDA device" in capsys.readouterr().out


@pytest.mark.slow
def test_cpu_smoke_runs_the_same_code_with_tiny_models(tmp_path, capsys):
    out = tmp_path / "bench.json"
    assert gpu_bench.main(["--cpu-smoke", "--quick", "--boxes", "4", "--json", str(out)]) == 0
    import json

    report = json.loads(out.read_text())
    assert report["models"][0]["gdino_fps"] > 0 and report["worker"][0]["worker_fps"] > 0
