"""Helpers of the exactness tests: a replayed random source and bit patterns of floats."""

import struct


def bits(x):
    """The 8 bytes of ``x`` as a double (equal bits, not just equal values)."""
    return struct.pack("<d", float(x))


class Replay:
    """A zero-argument random source that returns given uniforms, in order."""

    def __init__(self):
        self.values = []

    def __call__(self):
        return self.values.pop(0)
