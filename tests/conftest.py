"""Shared test settings."""

from __future__ import annotations

import torch

# The networks in the tests are tiny: one intra-op thread is faster than several, and it keeps the
# suite fast and stable on machines whose cores are busy with other work (no thread oversubscription).
torch.set_num_threads(1)
