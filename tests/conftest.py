"""Shared test settings."""

from __future__ import annotations

import pytest
import torch

# The networks in the tests are tiny: one intra-op thread is faster than several, and it keeps the
# suite fast and stable on machines whose cores are busy with other work (no thread oversubscription).
torch.set_num_threads(1)


@pytest.fixture
def minari_root(tmp_path, monkeypatch):
    """A private MINARI_DATASETS_PATH, so tests never touch the user's Minari datasets."""
    pytest.importorskip("minari")
    root = tmp_path / "minari"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(root))
    return root
