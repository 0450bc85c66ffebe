"""When a preset is dominated by its controller's code defaults, in one room.

The rule the tuning protocol's validation applies to its candidates (``tools/tune_all.py``)
and the held-out study checks its presets by (``tools/heldout.py --defaults``): in a room, the
code defaults dominate a preset when they reach the target at least as often, hold its zone
about as well (their retention median is not below the preset's 95 % interval) and arrive
sooner beyond both arrival intervals (the defaults' upper end before the preset's lower end).
A faster controller that does not stay is not better: retention is what the objective's
second bound asks for.

Both arguments are :func:`sim.compare.summarize` dicts of the same room's runs.
"""

__all__ = ["dominated", "dominated_rooms"]


def dominated(preset, defaults):
    """Whether the code defaults' summary ``defaults`` dominates ``preset`` (one room)."""
    if defaults["reached"] < preset["reached"]:
        return False
    p_ret, d_ret = preset.get("retention_ci", [None])[0], defaults.get("retention_median")
    if p_ret is not None and (d_ret is None or d_ret < p_ret):
        return False  # faster, but it does not stay: not better
    d_hi = defaults["arrival_ci_s"][1]
    p_lo = preset["arrival_ci_s"][0]
    if d_hi is None:  # the defaults' interval reaches 'never arrived'
        return False
    if p_lo is None:
        return True
    return d_hi < p_lo


def dominated_rooms(preset, defaults):
    """The rooms (keys of both ``{room: summary}`` dicts, in ``preset``'s order) where
    ``defaults`` dominates ``preset``."""
    return [room for room in preset if dominated(preset[room], defaults[room])]
