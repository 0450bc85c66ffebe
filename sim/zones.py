"""The study's zones around the lamps (thesis section 5.1), shared by rooms and metrics.

A room carries them as data (``capture_radius``, ``crossing_radius``, these
defaults); :mod:`sim.metrics` measures against them. The *target* is the lamp
whose zone counts as arriving; every other lamp is a *decoy*, with a zone of
the same ``capture_radius``. Where a run ended (:func:`ended_at`) is the zone
its final position lies in: ``"target"``, else ``"decoy"``, else None. They
sit here, apart from both, so a room is data without importing the metrics.
"""

import math

__all__ = ["CAPTURE_RADIUS_M", "CROSSING_RADIUS_M", "MAX_RADIUS_M", "TARGET", "DECOY",
           "ended_at"]

CAPTURE_RADIUS_M = 1.0  # capture zone (thesis 5.1)
CROSSING_RADIUS_M = 0.1  # "exact" goal crossing (thesis 5.1)
MAX_RADIUS_M = 1000.0  # a zone beyond any arena a robot runs in (and the figures can draw)

TARGET = "target"
DECOY = "decoy"


def ended_at(x, y, target, decoys=(), radius=CAPTURE_RADIUS_M):
    """``"target"`` when ``(x, y)`` is within ``radius`` of ``target``; else ``"decoy"`` when
    within ``radius`` of any of ``decoys`` (points); else None."""
    if math.hypot(x - target[0], y - target[1]) <= radius:
        return TARGET
    for dx, dy in decoys:
        if math.hypot(x - dx, y - dy) <= radius:
            return DECOY
    return None
