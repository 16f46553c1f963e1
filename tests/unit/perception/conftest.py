from __future__ import annotations

import pytest


@pytest.fixture(scope="session")
def tiny_model_dirs(tmp_path_factory):
    """Tiny random Grounding DINO and SAM saved in the Hugging Face layout (built once per session)."""
    import torch

    from services.perception.tools.tiny_models import save_tiny_gdino, save_tiny_sam

    torch.manual_seed(0)
    root = tmp_path_factory.mktemp("tiny-models")
    return save_tiny_gdino(root / "gdino"), save_tiny_sam(root / "sam")
