"""The batch swarm's team and BEECLUST form against the scalar code, exactly where they can be.

:class:`sim.batch_team.BatchTeam` runs the sharing rules for many runs at once; here it and
the scalar swarm's objects (:class:`minitaxis.sharing.TeamController`,
:class:`~minitaxis.sharing.TeamView`, :class:`sim.comm.Network`, in :mod:`sim.swarm`'s order)
are fed the same readings, positions and Q-tables, slot by slot, and must give the same team
bests, merged tables (bit for bit), messages, bytes and deliveries. Losses by ``drop_rate``
draw from different streams, so only rates 0 and 1 are compared exactly. The BEECLUST batch
form is replayed through :class:`minitaxis.baselines.beeclust.Beeclust` with its hazards and
uniforms.
"""

import math
import random

import numpy as np
import pytest

from minitaxis import sharing
from minitaxis.baselines.beeclust import Beeclust
from sim import comm
from sim.batch_controllers.beeclust import BatchBeeclust
from sim.batch_team import BatchTeam, id_order
from sim.engine import Job
from sim.swarm import robot_id


class _Scalar:
    """A controller with a Q-table the test sets, for TeamController."""

    def __init__(self):
        self.team_best = None
        self.q = [0.0] * 8
        self.linear = self.angular = 0.0

    def act(self, x):
        pass

    def q_values(self):
        return list(self.q)

    def load_q(self, values):
        self.q = list(values)


class _Form:
    """The batch side: steps, Q-tables and team_best of ``n`` robots."""

    def __init__(self, n):
        self.n = n
        self.steps = np.zeros(n, dtype=np.int64)
        self.q = np.zeros((n, 8))
        self.team_best = None

    def q_values(self):
        return self.q

    def load_q(self, rows, values):
        self.q[rows] = values


def _replay(mode, sizes, slots, interval, team, network, seed):
    """Both sides over ``slots`` slots of runs with ``sizes`` robots; what each saw."""
    rng = random.Random(seed)
    run = [r for r, n in enumerate(sizes) for _ in range(n)]
    local = [k for n in sizes for k in range(n)]
    n = len(run)
    crew = BatchTeam(mode, run, local, [sizes[r] for r in run], list(range(n)),
                     [team] * n, [network] * n)
    form = _Form(n)
    starts = [sum(sizes[:r]) for r in range(len(sizes))]
    scal, views, nets = [], [], []
    settings = sharing.settings(team)
    for r, size in enumerate(sizes):
        ids = [robot_id(k) for k in range(size)]
        vs = [sharing.TeamView(ids[k], settings["team_timeout_s"], ids) for k in range(size)]
        scal.append([sharing.TeamController(_Scalar(), mode, v, settings["merge_every"],
                                            settings["period_s"]) for v in vs])
        views.append(vs)
        nets.append(comm.Network(size, random.Random(r).random, **comm.settings(network)))
    seen = []
    for k in range(slots):
        t = k * interval
        x = np.array([rng.uniform(-5.0, 40.0) for _ in range(n)])
        px = np.array([rng.uniform(0.0, 4.0) for _ in range(n)])
        py = np.array([rng.uniform(0.0, 4.0) for _ in range(n)])
        deciding = np.array([rng.random() > 0.2 for _ in range(n)])
        tables = np.array([[rng.uniform(-3.0, 3.0) for _ in range(8)] for _ in range(n)])
        # the batch side
        crew.receive(t)
        crew.before(form, x, deciding)
        form.q = np.where(deciding[:, None], tables, form.q)  # the decision's update
        form.steps += deciding
        crew.after(form, deciding)
        crew.send(form, t, k, px, py)
        # the scalar side, run by run (sim.swarm's loop)
        for r, size in enumerate(sizes):
            net = nets[r]
            for j, msg, _ in net.deliver(t):
                views[r][j].receive(msg, t, checked=True)
            for v in views[r]:
                v.expire(t)
            for i, c in enumerate(scal[r]):
                g = starts[r] + i
                if not deciding[g]:
                    continue
                c.controller.q = list(tables[g])
                c.act(float(x[g]))
                assert c.team_best == crew.team_best[g]
                if mode == sharing.BEST_READING:
                    assert form.team_best[g] == c.controller.team_best
                assert c.controller.q == form.q[g].tolist()  # merged the same, bit for bit
            pos = [(float(px[starts[r] + i]), float(py[starts[r] + i])) for i in range(size)]
            for i, c in enumerate(scal[r]):
                if c.due(t):
                    net.send(i, c.message(t), t, pos)
        seen.append(crew.team_best.copy())
    for r in range(len(sizes)):
        counts, got = crew.run_counts(r)
        assert counts == nets[r].counts
        assert got["merges"] == sum(c.merges for c in scal[r])
        assert got["accepted"] == sum(v.accepted for v in views[r])
    return crew


@pytest.mark.parametrize("mode", [sharing.BEST_READING, sharing.Q_AVERAGE, sharing.Q_BEST])
@pytest.mark.parametrize("team,network", [
    ({}, {}),
    ({"period_s": 1.0, "merge_every": 3, "team_timeout_s": 1.5}, {"latency_s": 1.0}),
    ({"merge_every": 2}, {"comm_range_m": 2.0, "drop_rate": 1.0}),
    ({"merge_every": 1, "team_timeout_s": 0.6}, {"comm_range_m": 1.5, "latency_s": 0.5}),
])
def test_every_rule_matches_the_scalar_team_copy_for_copy(mode, team, network):
    crew = _replay(mode, [3, 1, 5, 2], 40, 0.5, team, network, seed=len(repr(team)))
    assert crew.counts["sent"].sum() > 0


def test_twelve_robots_list_their_peers_in_id_order():
    assert [robot_id(k) for k in id_order(12)][:4] == ["robot_1", "robot_10", "robot_11",
                                                       "robot_12"]
    _replay(sharing.Q_AVERAGE, [12], 25, 1.0, {"merge_every": 1}, {}, seed=3)


def test_losses_follow_the_drop_rate():
    crew = _replay(sharing.BEST_READING, [4] * 30, 30, 0.5, {}, {}, seed=1)
    assert crew.counts["dropped"].sum() == 0
    n = 4 * 30
    lossy = BatchTeam(sharing.BEST_READING, [i // 4 for i in range(n)], [i % 4 for i in range(n)],
                      [4] * n, list(range(n)), [{}] * n, [{"drop_rate": 0.3}] * n)
    form = _Form(n)
    for k in range(50):
        lossy.receive(k * 0.5)
        lossy.before(form, np.ones(n), np.ones(n, dtype=bool))
        lossy.send(form, k * 0.5, k, np.zeros(n), np.zeros(n))
    copies = 50 * n * 3
    p = lossy.counts["dropped"].sum() / copies
    assert abs(p - 0.3) < 4 * math.sqrt(0.3 * 0.7 / copies)


def _beeclust_jobs(rng, n):
    jobs = []
    for i in range(n):
        own = {"speed": rng.uniform(0.05, 0.3), "turn_rate": rng.uniform(0.3, 1.9),
               "turn_min": rng.uniform(0.0, 180.0), "wait_max": rng.uniform(0.0, 100.0),
               "theta": rng.uniform(1.0, 1000.0), "interval": rng.choice([0.25, 0.5, 1.0])}
        jobs.append(Job("decoy-window", seed=i, controller="beeclust",
                        controller_settings=own, interval_s=own["interval"]))
    return jobs


class _Words:
    def __init__(self, ur, us):
        self.ur, self.us = ur, us

    def u_rate(self):
        return self.ur

    def sign_coin(self):
        return self.us < 0.5


def test_beeclust_form_replays_bit_for_bit_through_the_scalar_controller():
    rng = random.Random(7)
    n = 40
    jobs = _beeclust_jobs(rng, n)
    form = BatchBeeclust(jobs)
    draws = [[] for _ in range(n)]
    scalar = [Beeclust(rng=(lambda i=i: draws[i].pop(0)), **dict(j.controller_settings))
              for i, j in enumerate(jobs)]
    modes = set()
    for k in range(300):
        x = np.array([rng.uniform(0.0, 45.0) for _ in range(n)])
        robot = np.array([rng.random() < 0.08 for _ in range(n)])
        wall = np.array([rng.random() < 0.08 for _ in range(n)])
        hazard = robot | wall
        ur = np.array([rng.random() for _ in range(n)])
        us = np.array([rng.random() for _ in range(n)])
        form.notice_hazards(robot=robot)
        form.notice_hazards(wall=hazard)  # the engine's order: meetings, then every hazard
        skip = np.flatnonzero(hazard)
        v, w = form.decide(x, _Words(ur, us), k == 0, skip if len(skip) else None)
        for i, c in enumerate(scalar):
            if hazard[i]:
                c.notice_hazard("robot" if robot[i] else "bump")
                continue
            draws[i][:] = [float(ur[i]), float(us[i])]
            c.act(float(x[i]))
            assert (c.linear, c.angular) == (v[i], w[i]), (k, i)
            assert (c.phase, c.state, c.mode) == (form.phase[i], form.state[i], form.mode[i])
            assert (c.wait_s, c.turn_rad) == (form.wait_s[i], form.turn_rad[i])
        modes.update(form.mode.tolist())
    assert modes == {0, 1, 2}  # every robot's runs, waits and turns were replayed
