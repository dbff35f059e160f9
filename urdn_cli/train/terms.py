"""The loss terms a training step logs, named once: ``metrics.jsonl`` records, TensorBoard's ``train/<term>``,
``urdn train``'s progress bar and the experiments' retrain check all read ``TERMS``."""

from __future__ import annotations

#: the total loss, then its parts (``train/objective.py``), each a sum over the scales n = 0..3 weighted
#: 1/2^n: the forward photometric error, the backward one, the edge-aware smoothness (before β) and the
#: cross-sequence consistency (before γ); all unitless
TERMS = ("loss", "photo", "photo_bwd", "smooth", "consist")
