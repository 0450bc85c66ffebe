"""The team of the batch swarm: every sharing mode and the network, vectorised over robots.

:class:`BatchTeam` is, for every robot of a batch of swarm runs at once, what
the scalar swarm engine does with one :class:`minitaxis.sharing.TeamController`
and :class:`~minitaxis.sharing.TeamView` per robot and one
:class:`sim.comm.Network` per run: the same rules, in the same order within a
slot (:mod:`sim.swarm`'s loop), taken from the same places:

1. *receive*, before the decisions: every copy that has arrived by ``t``
   (``arrival <= t + 1e-9``) enters its receiver's view (the newest of each
   peer; its arrival time ``t``); then each view forgets the peers silent for
   longer than ``team_timeout_s``;
2. *before* a robot's decision: ``own_best`` (its largest reading) and
   ``team_best = max(own_best, the view's bests)``; in ``best-reading`` the
   learner's epsilon rule takes ``team_best`` (:mod:`minitaxis.variants`);
3. *after* it, in ``q-average`` and ``q-best``: every ``merge_every`` decisions
   the Q-table becomes the mode's merge of its own and the view's tables,
   peers in id order (:func:`minitaxis.sharing.q_average`,
   :func:`~minitaxis.sharing.q_best`: the same sums, left to right);
4. *send*, after every decision of the slot: each robot whose message is due
   (:meth:`TeamController.due`'s test) broadcasts ``(seq, own_best, Q)``; its
   copy to each peer is out of range (centre distance > ``comm_range_m``),
   dropped (a uniform < ``drop_rate``) or in flight until ``t + latency_s``;
   ``messages`` and ``bytes`` count broadcasts and
   :func:`minitaxis.sharing.wire_size`, as :class:`sim.comm.Network` does.

Every message of the simulated robots is valid and each peer's sequence
numbers rise, so every copy delivered is accepted (the views' ``rejected``
stay 0, as on the scalar engine). The losses draw from the counter-based
``comm`` stream of each receiver (:mod:`sim.batch_rng`), not from the scalar
run's ``"comm"`` stream: the same rules, other random numbers (the two engines
agree in distribution; ``tests/test_batch_team.py`` checks the rules copy for
copy against :class:`~minitaxis.sharing.TeamView` and :class:`sim.comm.Network`).
"""

import numpy as np

from minitaxis import sharing
from sim import comm
from sim.batch_rng import GAMMA, keys, mix
from sim.swarm import robot_id

__all__ = ["BatchTeam", "id_order"]

_MASK64 = (1 << 64) - 1
_TO_UNIT53 = 2.0 ** -53
_WORDS_PER_SLOT = 64  # comm words per receiver and slot: one per peer rank (at most 64 robots)


def id_order(n):
    """The local indices of a team of ``n`` robots sorted by their ids (:func:`robot_id`),
    the order a view lists its peers in (``robot_10`` before ``robot_2``)."""
    return sorted(range(n), key=robot_id)


class BatchTeam:
    """The team state of a batch's robots (see the module docstring).

    ``BatchTeam(mode, run, local, sizes, seeds, team, network)``, per robot (the batch's
    sorted order, each run's robots contiguous): ``run`` its run (0..), ``local`` its index in
    the run, ``sizes`` its run's robot count, ``seeds`` its batch seed, ``team`` and
    ``network`` its run's settings (:func:`minitaxis.sharing.settings`,
    :func:`sim.comm.settings`).
    """

    def __init__(self, mode, run, local, sizes, seeds, team, network):
        self.mode = sharing.mode(mode)
        run = np.asarray(run, dtype=np.int64)
        local = np.asarray(local, dtype=np.int64)
        n = self.n = len(run)
        width = self.width = max(1, int(max(sizes)) if n else 1)
        where = dict(((int(r), int(k)), i) for i, (r, k) in enumerate(zip(run, local)))
        self.sender = np.full((n, width), -1, dtype=np.int64)  # the peer of id rank r
        orders = {}
        for i in range(n):
            size = int(sizes[i])
            order = orders.get(size)
            if order is None:
                order = orders[size] = id_order(size)
            for r, k in enumerate(order):
                if k != local[i]:
                    self.sender[i, r] = where[(int(run[i]), k)]
        self.run = run
        team = [sharing.settings(t) for t in team]
        network = [comm.settings(c) for c in network]
        self.period = np.array([t["period_s"] for t in team])
        self.merge_every = np.array([t["merge_every"] for t in team], dtype=np.int64)
        self.timeout = np.array([t["team_timeout_s"] for t in team])
        self.range = np.array([c["comm_range_m"] for c in network])
        self.drop = np.array([c["drop_rate"] for c in network])
        self.latency = np.array([c["latency_s"] for c in network])
        q = (0.0,) * sharing.Q_SIZE if self.mode.sends_q else None
        self.wire = np.array([sharing.wire_size(sharing.TeamMessage(robot_id(int(k)), 0, 0.0,
                                                                    q, 0.0)) for k in local],
                             dtype=np.int64)
        self.key = keys(list(seeds), "comm").reshape(-1, 1)
        self.own_best = np.zeros(n)
        self.has_best = np.zeros(n, dtype=bool)
        self.last_sent = np.zeros(n)
        self.has_sent = np.zeros(n, dtype=bool)
        self.held = np.zeros((n, width), dtype=bool)
        self.h_best = np.zeros((n, width))
        self.h_at = np.zeros((n, width))
        self.h_q = np.zeros((n, width, sharing.Q_SIZE)) if self.mode.sends_q else None
        self.team_best = np.zeros(n)  # of each robot's last decision (its trace's team_best)
        self._flight = []  # [arrival, mask, best, q] per sending slot, oldest first
        self.counts = dict((c, np.zeros(n, dtype=np.int64)) for c in comm.COUNTS)
        self.accepted = np.zeros(n, dtype=np.int64)
        self.merges = np.zeros(n, dtype=np.int64)
        self.m = n

    # -- the slot's four steps ----------------------------------------------------------------
    def receive(self, t):
        """Step 1: deliver what has arrived by ``t``, then forget the silent peers."""
        m = self.m
        now = np.broadcast_to(np.asarray(t, dtype=np.float64), (m,))[:, None]
        keep = []
        for entry in self._flight:
            arrival, mask, best, q = entry
            ready = mask & (arrival <= now + 1e-9)
            if ready.any():
                self.held |= ready
                self.h_best[ready] = best[ready]
                self.h_at[ready] = np.broadcast_to(now, ready.shape)[ready]
                if q is not None:
                    self.h_q[ready] = q[ready]
                got = ready.sum(axis=1)
                self.counts["delivered"][:m] += got
                self.accepted[:m] += got
                mask &= ~ready
            if mask.any():
                keep.append(entry)
        self._flight = keep
        self.held &= ~(now - self.h_at > self.timeout[:, None])

    def before(self, ctrl, reading, deciding):
        """Step 2 for the robots ``deciding`` (bool mask), their readings ``reading``."""
        x = np.asarray(reading, dtype=np.float64)
        up = deciding & (~self.has_best | (x > self.own_best))
        self.own_best = np.where(up, x, self.own_best)
        self.has_best |= deciding
        peers = np.where(self.held, self.h_best, -np.inf).max(axis=1)
        best = np.where(peers > self.own_best, peers, self.own_best)
        self.team_best = np.where(deciding, best, self.team_best)
        if self.mode.uses_best:
            ctrl.team_best = best

    def after(self, ctrl, deciding):
        """Step 3: the merges due after the decision of the robots ``deciding``."""
        merge = self.mode.merge
        if merge is None:
            return
        due = deciding & (ctrl.steps % self.merge_every == 0) & self.held.any(axis=1)
        if not due.any():
            return
        rows = np.flatnonzero(due)
        held = self.held[rows]
        tables = self.h_q[rows]
        total = np.array(ctrl.q_values()[rows])
        for r in range(self.width):  # own first, then the peers in id order
            h = held[:, r:r + 1]
            if not h.any():
                continue
            if merge is sharing.q_average:
                total = np.where(h, total + tables[:, r], total)
            else:
                total = np.where(h & (tables[:, r] > total), tables[:, r], total)
        if merge is sharing.q_average:
            total = total / (held.sum(axis=1) + 1).astype(np.float64)[:, None]
        ctrl.load_q(rows, total)
        self.merges[:self.m][rows] += 1

    def send(self, ctrl, t, k, x, y):
        """Step 4 at slot ``k`` (time ``t``), the robots at ``(x, y)``."""
        m = self.m
        due = self.has_best & (~self.has_sent | (t - self.last_sent >= self.period - 1e-9))
        if not due.any():
            return
        counts = self.counts
        counts["sent"][:m] += due
        counts["bytes"][:m] += np.where(due, self.wire, 0)
        self.last_sent = np.where(due, t, self.last_sent)
        self.has_sent |= due
        sender = self.sender
        peer = np.where(sender >= 0, sender, 0)
        copy = (sender >= 0) & due[peer]
        if not copy.any():
            return
        far = copy & (np.hypot(x[:, None] - x[peer], y[:, None] - y[peer]) >
                      self.range[:, None])
        copy &= ~far
        lost = copy & (self._uniforms(k) < self.drop[:, None])
        copy &= ~lost
        counts["out_of_range"][:m] += far.sum(axis=1)
        counts["dropped"][:m] += lost.sum(axis=1)
        if copy.any():
            q = None if self.h_q is None else np.array(ctrl.q_values())[peer]
            arrival = np.broadcast_to((t + self.latency)[:, None], copy.shape).copy()
            self._flight.append([arrival, copy, self.own_best[peer], q])

    def _uniforms(self, k):
        """The loss uniform of each receiver's copy from each peer rank at slot ``k``."""
        off = np.array([((_WORDS_PER_SLOT * k + r + 1) * GAMMA) & _MASK64
                        for r in range(self.width)], dtype=np.uint64).reshape(1, -1)
        z = self.key + off
        mix(z, np.empty_like(z))
        return np.right_shift(z, np.uint64(11)) * _TO_UNIT53

    # -- the batch's bookkeeping ---------------------------------------------------------------
    def shrink(self, m):
        """Keep robots ``[:m]`` (whole runs: no kept robot hears a dropped one)."""
        for name in ("own_best", "has_best", "last_sent", "has_sent", "held", "h_best", "h_at",
                     "team_best", "period", "merge_every", "timeout", "range", "drop",
                     "latency", "wire", "sender", "key"):
            setattr(self, name, getattr(self, name)[:m])
        if self.h_q is not None:
            self.h_q = self.h_q[:m]
        for entry in self._flight:
            entry[0], entry[1], entry[2] = entry[0][:m], entry[1][:m], entry[2][:m]
            if entry[3] is not None:
                entry[3] = entry[3][:m]
        self._flight = [e for e in self._flight if e[1].any()]
        self.m = m

    def run_counts(self, run):
        """``(counts, team)`` of run ``run``: the network's counts (:data:`sim.comm.COUNTS`)
        and the views' (accepted, rejected by reason, merges), as :func:`sim.swarm.swarm_row`
        takes them."""
        mine = self.run == run
        counts = dict((c, int(v[mine].sum())) for c, v in self.counts.items())
        team = {"accepted": int(self.accepted[mine].sum()),
                "rejected": dict((r, 0) for r in sharing.REASONS),
                "merges": int(self.merges[mine].sum())}
        return counts, team
