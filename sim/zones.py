"""The study's two zones around the source (thesis section 5.1), shared by scenarios and metrics.

A scenario carries them as data (``capture_radius``, ``crossing_radius``
settings, these defaults); :mod:`sim.metrics` measures against them. They sit
here, apart from both, so a scenario is data without importing the metrics.
"""

__all__ = ["CAPTURE_RADIUS_M", "CROSSING_RADIUS_M"]

CAPTURE_RADIUS_M = 1.0  # capture zone (thesis 5.1)
CROSSING_RADIUS_M = 0.1  # "exact" goal crossing (thesis 5.1)
