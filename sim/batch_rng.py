"""Counter-based random numbers for the batch engine: one key per robot and stream.

The batch engine cannot afford a Python ``random.Random`` per robot, and a
single numpy generator shared by the batch would make a robot's run depend
on which other robots happen to share its batch. Instead every robot has a
64-bit *key* per stream (from its job's seed and the stream's name, as in
:func:`minitaxis.seeding.stream`), and word ``n`` of a stream is

    ``word(key, n) = mix(key + (n + 1) * GAMMA)  (mod 2**64)``

with ``mix`` the SplitMix64 finaliser and ``GAMMA`` its golden-ratio
increment: the ``n``-th output of a SplitMix64 generator started at ``key``.
Any word can be computed for all robots at once with a dozen integer ufuncs,
so a robot's stream depends only on its own seed: a job gives the same result
whether it runs alone or among 10 000 others. The key of a seed is itself
SplitMix64's first output from the seed xor a per-stream tag (:func:`keys`).

Layout (decision slot ``k`` = ``k``-th decision time of the run, used or not):

============ ========================= =========================================
stream       words                     use
============ ========================= =========================================
``decide``   ``2k``                    ``u_explore`` = high 32 bits / 2**32,
                                       ``u_switch`` = low 32 bits / 2**32
``decide``   ``2k + 1``                ``u_rate`` = high 32 bits / 2**32,
                                       ``u_action`` = bits 16..31 / 2**16,
                                       ``u_sign`` = bits 0..15 / 2**16
``world``    ``j``                     Box-Muller pair ``j`` of standard normals
``comm``     ``64 k + r``              the swarm's network (:mod:`sim.batch_team`): the
                                       loss uniform (high 53 bits / 2**53) of the
                                       copy the receiver gets at slot ``k`` from its
                                       peer of id rank ``r``
============ ========================= =========================================

``u_action`` and ``u_sign`` are only ever compared with 0.5 (a fair coin),
so 16 bits each are plenty; the thresholds that take any probability
(``u_explore < epsilon``, ``u_switch < p``) and the turn rate get 32 bits.
Every uniform is a float in [0, 1) that the scalar learner accepts as it is,
which is what the exactness test replays. A slot in which a robot does not
decide (a bump) leaves its words unused: the slot, not a per-robot counter,
indexes the stream, so all robots stay in step.
"""

import hashlib

import numpy as np

__all__ = ["GAMMA", "stream_key", "keys", "mix", "word", "Words", "Normals", "normal_pair",
           "block_slots"]

GAMMA = 0x9E3779B97F4A7C15  # SplitMix64 increment (2**64 / golden ratio)
_MASK64 = (1 << 64) - 1
_C1 = np.uint64(0xBF58476D1CE4E5B9)  # SplitMix64 finaliser constants
_C2 = np.uint64(0x94D049BB133111EB)
_S30, _S27, _S31 = np.uint64(30), np.uint64(27), np.uint64(31)
_S32, _S16 = np.uint64(32), np.uint64(16)
_LOW32 = np.uint64(0xFFFFFFFF)
_LOW16 = np.uint64(0xFFFF)
_BIT31 = np.uint64(1 << 31)
_BIT15 = np.uint64(1 << 15)
_TO_UNIT32 = 2.0 ** -32
_TO_UNIT16 = 2.0 ** -16
_TWO_PI = 2.0 * np.pi
STREAMS = ("decide", "world", "comm")


def stream_key(seed: int, name: str) -> int:
    """The 64-bit key of stream ``name`` for master ``seed`` (a hash of both)."""
    if name not in STREAMS:
        raise ValueError("unknown batch stream %r: expected one of %s" % (name, ", ".join(STREAMS)))
    text = ("minitaxis/batch/%d/%s" % (seed, name)).encode("ascii")
    return int.from_bytes(hashlib.blake2b(text, digest_size=8).digest(), "little")


def keys(seeds, name: str) -> np.ndarray:
    """The keys of stream ``name`` for every seed, as a uint64 array: SplitMix64's first
    output from the seed (mod 2**64) xor the stream's :func:`stream_key` of seed 0,
    vectorised (about 1 ms per 10 000 seeds)."""
    tag = np.uint64(stream_key(0, name))
    z = np.array([s & _MASK64 for s in seeds], dtype=np.uint64) ^ tag
    z += np.uint64(GAMMA)
    return mix(z, np.empty_like(z))


def mix(z: np.ndarray, tmp: np.ndarray) -> np.ndarray:
    """SplitMix64's finaliser applied to ``z`` in place (``tmp``: scratch of the same shape)."""
    np.right_shift(z, _S30, out=tmp)
    np.bitwise_xor(z, tmp, out=z)
    np.multiply(z, _C1, out=z)
    np.right_shift(z, _S27, out=tmp)
    np.bitwise_xor(z, tmp, out=z)
    np.multiply(z, _C2, out=z)
    np.right_shift(z, _S31, out=tmp)
    np.bitwise_xor(z, tmp, out=z)
    return z


def _offset(n: int) -> np.uint64:
    return np.uint64(((n + 1) * GAMMA) & _MASK64)


def word(key: np.ndarray, n: int, out: np.ndarray = None, tmp: np.ndarray = None) -> np.ndarray:
    """Word ``n`` of the streams with keys ``key`` (uint64 array of the same shape)."""
    if out is None:
        out = np.empty_like(key)
    if tmp is None:
        tmp = np.empty_like(key)
    np.add(key, _offset(n), out=out)
    return mix(out, tmp)


BLOCK_WORDS = 1 << 17  # words of one block of slots (about 1 MiB with its uniforms): bounds memory


def block_slots(n: int, limit: int = 64) -> int:
    """Slots per block for ``n`` robots: up to ``limit``, within :data:`BLOCK_WORDS`."""
    return max(1, min(limit, BLOCK_WORDS // max(1, 2 * n)))


class Words:
    """The decision uniforms of slot ``k`` for every robot, from the ``decide`` keys.

    ``draw(k)`` makes slot ``k``'s words :attr:`a` and :attr:`b` (uint64 words ``2k``,
    ``2k+1``) current; the accessors give the uniforms of the module's table. Words
    and uniforms are computed for a block of slots at once (:func:`block_slots`), so
    a slot costs a few slices, not a dozen array operations: the same values,
    element by element.
    """

    def __init__(self, key: np.ndarray):
        self._key = key.reshape(1, -1)
        self.n = key.shape[0]
        self._block = block_slots(self.n)
        self._k0 = None  # first slot of the block held
        self._j = 0

    def shrink(self, m: int) -> None:
        """Keep robots ``[:m]``."""
        self._key = self._key[:, :m]
        self.n = m
        if self._k0 is not None:
            for name in ("_a", "_b", "_ue", "_us", "_ur", "_ca", "_cs"):
                setattr(self, name, getattr(self, name)[:, :m])
            self._set(self._j)

    def _fill(self, k0: int) -> None:
        b = self._block
        off = np.array([((n + 1) * GAMMA) & _MASK64 for n in range(2 * k0, 2 * (k0 + b))],
                       dtype=np.uint64).reshape(-1, 1)
        z = self._key + off
        mix(z, np.empty_like(z))
        a, bw = z[0::2], z[1::2]
        self._a, self._b = a, bw
        self._ue = np.right_shift(a, _S32) * _TO_UNIT32
        self._us = np.bitwise_and(a, _LOW32) * _TO_UNIT32
        self._ur = np.right_shift(bw, _S32) * _TO_UNIT32
        self._ca = np.bitwise_and(bw, _BIT31) == 0
        self._cs = np.bitwise_and(bw, _BIT15) == 0
        self._k0 = k0

    def _set(self, j):
        self._j = j
        self.a = self._a[j]
        self.b = self._b[j]

    def draw(self, k: int) -> None:
        if self._k0 is None or not self._k0 <= k < self._k0 + self._block:
            self._fill(k)
        self._set(k - self._k0)

    def u_explore(self) -> np.ndarray:
        return self._ue[self._j]

    def u_switch(self) -> np.ndarray:
        return self._us[self._j]

    def u_rate(self) -> np.ndarray:
        return self._ur[self._j]

    def u_action(self) -> np.ndarray:
        """``u_action`` as a float (for recording; decisions use :meth:`action_coin`)."""
        u = np.bitwise_and(np.right_shift(self.b, _S16), _LOW16)
        return np.multiply(u, _TO_UNIT16)

    def u_sign(self) -> np.ndarray:
        """``u_sign`` as a float (for recording; commands use :meth:`sign_coin`)."""
        return np.multiply(np.bitwise_and(self.b, _LOW16), _TO_UNIT16)

    def action_coin(self) -> np.ndarray:
        """``u_action < 0.5``: bit 31 of word ``b`` is clear."""
        return self._ca[self._j]

    def sign_coin(self) -> np.ndarray:
        """``u_sign < 0.5``: bit 15 of word ``b`` is clear."""
        return self._cs[self._j]


class Normals:
    """The ``world`` stream's standard normals, ``per_slot`` per decision slot, in order:
    normal ``m`` is half ``m % 2`` of Box-Muller pair ``m // 2`` (word ``m // 2``),
    computed for a block of slots at once (:func:`block_slots`)."""

    def __init__(self, key: np.ndarray, per_slot: int):
        self.key = key
        self.per = per_slot
        self._block = block_slots(key.shape[0] * max(1, per_slot), 32)
        # the series or libm by the batch's size at the start (as the normals of one slot
        # were computed before blocks): a robot's normals do not change as runs end
        self._series = key.shape[0] >= 2048
        self._k0 = None
        self._z = None

    def _fill(self, k0):
        b, per = self._block, self.per
        m0, m1 = per * k0, per * (k0 + b)
        j0, j1 = m0 // 2, (m1 + 1) // 2
        offs = np.array([((j + 1) * GAMMA) & _MASK64 for j in range(j0, j1)],
                        dtype=np.uint64).reshape(-1, 1)
        z = self.key.reshape(1, -1) + offs
        mix(z, np.empty_like(z))
        z0, z1 = normal_pair(z.reshape(-1), self._series)
        pairs = np.stack([z0.reshape(z.shape), z1.reshape(z.shape)], axis=1)
        flat = pairs.reshape(-1, z.shape[1])  # normal 2j + h at row 2 (j - j0) + h
        self._z = flat[m0 - 2 * j0:m1 - 2 * j0]
        self._k0 = k0

    def slot(self, k: int, first: int = 0, count: int = None) -> list:
        """Normals ``first .. first + count - 1`` of slot ``k`` (all by default)."""
        count = self.per - first if count is None else count
        if not count:
            return []
        if self._k0 is None or not self._k0 <= k < self._k0 + self._block:
            self._fill(k)
        row = self.per * (k - self._k0) + first
        return [self._z[row + i] for i in range(count)]

    def shrink(self, m: int) -> None:
        self.key = self.key[:m]
        if self._z is not None:
            self._z = self._z[:, :m]


_ANGLE = {}  # series (None: by count, True, False) -> SinCos over [-pi, pi], made on first use


def normal_pair(w: np.ndarray, series=None):
    """Two standard normals per word, by Box-Muller as :class:`sim.world.Normals`:
    ``u1`` = high 32 bits / 2**32, ``u2`` = low 32 bits / 2**32,
    ``r = sqrt(-2 ln(1 - u2))``, then ``(r cos(2 pi u1), r sin(2 pi u1))``, the
    cosine and sine taken as ``-cos``, ``-sin`` of ``2 pi u1 - pi`` by
    :class:`sim.batch_world.SinCos` (within 2e-15 of libm, three times faster from
    2,048 words on); ``series`` True / False: by its series / libm whatever the count
    (the batch engine fixes it from the batch's size)."""
    angle = _ANGLE.get(series)
    if angle is None:
        from sim.batch_world import SinCos

        angle = _ANGLE[series] = SinCos(np.pi, series=series)
    u1 = np.multiply(np.right_shift(w, _S32), _TO_UNIT32)
    u2 = np.multiply(np.bitwise_and(w, _LOW32), _TO_UNIT32)
    np.subtract(1.0, u2, out=u2)
    np.log(u2, out=u2)
    np.multiply(u2, -2.0, out=u2)
    np.sqrt(u2, out=u2)
    np.multiply(u1, _TWO_PI, out=u1)
    np.subtract(u1, np.pi, out=u1)
    _, s, c = angle(u1, need_sinc=False)
    np.negative(u2, out=u2)
    return u2 * c, np.multiply(u2, s, out=s)
