"""SpeechEncoder: its size.

The contract it shares with every :class:`motioncraft.nn.TemporalConvEncoder` (frame alignment at several
rates, masking, receptive field, gradients, feature statistics, errors) is tested with this encoder in the
core's ``tests/nn/test_temporal.py``.
"""

from __future__ import annotations

from motioncraft_speech.encoder import SpeechEncoder


def test_small() -> None:
    assert sum(p.numel() for p in SpeechEncoder(out_dim=512).parameters()) < 500_000
