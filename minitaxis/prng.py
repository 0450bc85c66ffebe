"""A small seedable random source for boards: Wichmann-Hill (1982).

MicroPython has no ``random.Random``, only one module-wide generator, so a
learner and a motion primitive built there without their own source would
share (and reseed) one stream. :class:`WichmannHill` gives each its own:
three small multiplicative congruential generators whose products stay below
2**23, so every integer is a MicroPython small int even on 32-bit ports, and
the same seed gives the same floats under CPython and MicroPython.

Reference: B. A. Wichmann and I. D. Hill, "Algorithm AS 183: An efficient and
portable pseudo-random number generator", Applied Statistics 31 (1982) 188-190.
Period about 6.95e12; good enough for exploration noise, not for cryptography.
"""

from minitaxis.errors import BadParameter


def check_stream(rng):
    """``rng`` if it is callable (a zero-argument source of draws), else :class:`BadParameter`."""
    if not callable(rng):
        raise BadParameter("rng=%r is invalid: expected a zero-argument callable" % (rng,))
    return rng


def own_stream(rng, seed):
    """``rng`` checked by :func:`check_stream`, or, if ``None``, a float stream of the
    caller's own seeded with ``seed``: ``random.Random(seed).random`` under CPython,
    ``XorShift32(seed).random`` on MicroPython, which has no ``random.Random`` and
    whose one module-wide generator a learner and a motion would share."""
    if rng is not None:
        return check_stream(rng)
    import random

    if hasattr(random, "Random"):
        return random.Random(seed).random
    return XorShift32(seed).random



class WichmannHill:
    """``WichmannHill(seed).random`` is a zero-argument callable returning floats in [0, 1)."""

    __slots__ = ("_x", "_y", "_z")

    def __init__(self, seed=0):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError("seed=%r is invalid: expected an integer >= 0" % (seed,))
        a, x = divmod(seed, 30268)
        a, y = divmod(a, 30306)
        z = a % 30322
        self._x = x + 1
        self._y = y + 1
        self._z = z + 1

    def random(self):
        """The next float in [0, 1)."""
        self._x = (171 * self._x) % 30269
        self._y = (172 * self._y) % 30307
        self._z = (170 * self._z) % 30323
        return (self._x / 30269.0 + self._y / 30307.0 + self._z / 30323.0) % 1.0


class XorShift32:
    """Marsaglia's xorshift32 (13, 17, 5) with its 32-bit state held as two 16-bit halves.

    ``XorShift32(seed)``: ``next24()`` returns the next int in [0, 2**24) (the
    high 24 bits of the 32-bit state), ``random()`` the same as a float,
    ``next24() / 2**24`` (one float per call). Every intermediate is an int
    below 2**29, a MicroPython small int even on 32-bit ports, so a draw
    allocates nothing (``next24``) and every port gives the same sequence.
    Period 2**32 - 1.

    Seeding: the 32-bit state is ``seed`` folded to 32 bits (xor of its 32-bit
    words), xored with ``0x9E3779B9``; a zero state becomes 1. Eight steps are
    then discarded, so that small neighbouring seeds give unrelated streams.

    Reference: G. Marsaglia, "Xorshift RNGs", Journal of Statistical Software
    8(14), 2003. Good enough for exploration noise, not for cryptography.
    """

    __slots__ = ("_hi", "_lo")

    def __init__(self, seed=0):
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise ValueError("seed=%r is invalid: expected an integer >= 0" % (seed,))
        hi = 0x9E37
        lo = 0x79B9
        while seed:  # fold 16 bits at a time: small ints only, any seed size
            lo ^= seed & 0xFFFF
            seed >>= 16
            hi ^= seed & 0xFFFF
            seed >>= 16
        if hi == 0 and lo == 0:
            lo = 1
        self._hi = hi
        self._lo = lo
        for _ in range(8):
            self.next24()

    def next24(self):
        """The next int in [0, 2**24)."""
        hi = self._hi
        lo = self._lo
        # x ^= x << 13
        hi ^= ((hi << 13) | (lo >> 3)) & 0xFFFF
        lo ^= (lo << 13) & 0xFFFF
        # x ^= x >> 17
        lo ^= hi >> 1
        # x ^= x << 5
        hi ^= ((hi << 5) | (lo >> 11)) & 0xFFFF
        lo ^= (lo << 5) & 0xFFFF
        self._hi = hi
        self._lo = lo
        return (hi << 8) | (lo >> 8)

    def random(self):
        """The next float in [0, 1): ``next24() / 2**24``, exact in any float format."""
        return self.next24() / 16777216.0

    def state(self):
        """The state as one int in [1, 2**32) (for checkpoints and tests)."""
        return (self._hi << 16) | self._lo
