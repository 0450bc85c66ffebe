"""Confidence intervals on counts: the Wilson score interval, the one every table uses.

A count ``k`` of ``n`` runs (reached the target, ended at a decoy) is reported
with its Wilson score interval (Wilson 1927; Newcombe 1998, method 3): with
``p = k/n`` and ``z`` the normal quantile of ``(1 + level)/2`` (1.96 for 95 %)::

    centre = (p + z^2 / (2n)) / (1 + z^2/n)
    half   = z / (1 + z^2/n) * sqrt(p (1 - p) / n + z^2 / (4 n^2))

It stays inside [0, 1] and is not degenerate at ``k = 0`` or ``k = n``
(``0/20`` gives ``[0, 0.161]``, where the textbook ``p +- z sqrt(p(1-p)/n)``
gives ``[0, 0]``). The medians' intervals are bootstrapped instead
(:func:`sim.compare.bootstrap_median`).
"""

import math
from statistics import NormalDist

__all__ = ["wilson_interval", "LEVEL", "format_count"]

LEVEL = 0.95


def wilson_interval(k, n, level=LEVEL):
    """``[low, high]``, the Wilson score interval of ``k`` successes in ``n`` trials (shares
    in [0, 1]); ``[None, None]`` when ``n == 0``."""
    for name, value in (("k", k), ("n", n)):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError("%s=%r is invalid: expected a count >= 0" % (name, value))
    if k > n:
        raise ValueError("k=%r is more than n=%r" % (k, n))
    if not 0.0 < level < 1.0:
        raise ValueError("level=%r is invalid: expected 0 < level < 1" % (level,))
    if n == 0:
        return [None, None]
    z = NormalDist().inv_cdf(0.5 + level / 2.0)
    z2 = z * z
    p = k / n
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z / denom * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n))
    low = 0.0 if k == 0 else max(0.0, centre - half)
    high = 1.0 if k == n else min(1.0, centre + half)
    return [low, high]


def format_count(k, n, level=LEVEL):
    """``"k/n [lo-hi %]"``, the count with its Wilson interval in percent (one decimal)."""
    low, high = wilson_interval(k, n, level)
    if low is None:
        return "%d/%d" % (k, n)
    return "%d/%d [%.1f-%.1f %%]" % (k, n, 100.0 * low, 100.0 * high)
