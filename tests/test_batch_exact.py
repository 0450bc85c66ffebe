"""End to end: what the batch engine drew and read, replayed through the scalar core.

``run_batch(jobs, record=True)`` records, per robot and decision slot, the
reading its learner consumed, the three uniforms of the learner and the two of
the motion primitive. Fed to :class:`minitaxis.Learner` and
:class:`minitaxis.motion.Motion` one robot at a time, they must give the same
phases, states, actions, rewards, Q values and commands, bit for bit, for
random scenarios, parameters (numeric ones and the filter's window per robot, the
other variant switches per batch),
motion settings and batches of up to a few hundred robots. The recorded poses
and readings must also be those of the scalar kinematics and fields.
"""

import math

import numpy as np
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import Learner, Params
from minitaxis.motion import Motion
from sim.batch import run_batch, run_jobs
from sim.engine import Job
from sim.kinematics import arc
from sim.scenarios import NAMES
from support import Replay, bits

VARIANTS = [{}, {}, {"reward_rule": "active-penalty"}, {"filter_window": 2},
            {"epsilon_schedule": "decay"}, {"epsilon_schedule": "stay-explore"}]



@st.composite
def batches(draw):
    name = draw(st.sampled_from(NAMES))
    n = draw(st.sampled_from([1, 2, 17, 120, 300]))
    interval = draw(st.sampled_from([0.5, 1.0, 1.5]))
    duration = draw(st.sampled_from([10.0, 30.0, 45.5]))
    variant = draw(st.sampled_from(VARIANTS))
    settings_ = {}
    if draw(st.booleans()):
        settings_["sensor_noise"] = draw(st.sampled_from([0.0, 0.3]))
    seed0 = draw(st.integers(0, 10 ** 6))
    rng = np.random.default_rng(seed0)
    jobs = []
    for i in range(n):
        learner = dict(variant, epsilon=float(rng.uniform(0.0, 0.5)),
                       learning_rate=float(rng.uniform(0.05, 1.0)),
                       discount=float(rng.uniform(0.0, 0.9)),
                       p_active_to_passive=float(rng.uniform(0.0, 1.0)),
                       p_passive_to_active=float(rng.uniform(0.0, 0.5)),
                       initial_phase=int(rng.integers(0, 2)))
        if "filter_window" in variant:  # each robot its own window
            learner["filter_window"] = int(rng.integers(2, 7))
        lo, hi = sorted(rng.uniform(0.5, 1.9, 2))
        motion = {"active_speed": float(rng.uniform(0.05, 0.306)),
                  "heading_noise": float(rng.uniform(0.0, 0.5)),
                  "turn_rate_min": float(lo), "turn_rate_max": float(hi)}
        jobs.append(Job(name, start_index=int(rng.integers(0, 5)), seed=seed0 + i,
                        duration_s=duration, interval_s=interval, controller_settings=learner,
                        motion_settings=motion, scenario_settings=settings_))
    return jobs


@settings(max_examples=14, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.data_too_large])
@given(batches())
def test_every_robot_replays_bit_for_bit_through_the_scalar_core(jobs):
    check_replay(jobs)


def test_bumped_robots_replay_too():
    jobs = [Job("angled-lamp", start_index=i % 5, seed=i, duration_s=45.5, interval_s=0.5,
                controller_settings={"epsilon": 0.3}) for i in range(150)]
    assert check_replay(jobs) > 0


def check_replay(jobs):
    """Replay every robot of ``jobs`` through the scalar core; the number of bumps."""
    results, rec = run_batch(jobs, record=True)
    scen = jobs[0].build_scenario()
    slots = rec.times.shape[0]
    k = 0
    while k * jobs[0].interval_s < jobs[0].duration_s - 1e-9:  # run_loop's decision times
        k += 1
    assert slots == k
    for i, job in enumerate(jobs):
        src, msrc = Replay(), Replay()
        learner = Learner(Params(**job.controller_settings), src)
        motion = Motion(msrc, **job.motion_settings)
        decided = 0
        for k in range(slots):
            if not rec.decided[k, i]:
                continue
            decided += 1
            src.values = [float(rec.u_explore[k, i]), float(rec.u_action[k, i]),
                          float(rec.u_switch[k, i])]
            phase = learner.step(float(rec.reading[k, i]))
            assert not src.values
            assert phase == int(rec.phase[k, i])
            assert learner.state == int(rec.state[k, i])
            assert learner.action == int(rec.action[k, i])
            assert bits(learner.reward) == bits(rec.reward[k, i])
            msrc.values = [float(rec.u_rate[k, i]), float(rec.u_sign[k, i])]
            motion.command(phase)
            assert bits(motion.linear) == bits(rec.v[k, i])
            assert bits(motion.angular) == bits(rec.w[k, i])
        assert [bits(v) for row in learner.q for v in row] == \
            [bits(v) for v in rec.q[i].reshape(-1)]
        assert results[i]["decisions"] == decided == learner.steps
        # the poses follow the exact arcs of the recorded commands (no bump in between)
        for k in range(slots - 1):
            if rec.decided[k + 1, i] and rec.decided[k, i]:
                dt = rec.times[k + 1, i] - rec.times[k, i]
                ex, ey, eh = arc(rec.x[k, i], rec.y[k, i], rec.heading[k, i], rec.v[k, i],
                                 rec.w[k, i], dt)
                assert abs(rec.x[k + 1, i] - ex) < 1e-9 and abs(rec.y[k + 1, i] - ey) < 1e-9
                assert abs(math.remainder(rec.heading[k + 1, i] - eh, 2 * math.pi)) < 1e-9
        # the readings are the field's at the sensor point, with the recorded normals
        off = scen.sensor_offset
        for k in range(0, slots, 5):
            if not rec.decided[k, i]:
                continue
            h = rec.heading[k, i]
            xi = rec.normals[k, :, i]
            c = scen.field.sample(rec.x[k, i] + off * math.cos(h), rec.y[k, i] + off * math.sin(h),
                                  h, float(xi[0]) if scen.field.noisy else 0.0)
            c += scen.sensor_noise * (float(xi[-1]) if scen.sensor_noise else 0.0)
            got = rec.reading[k, i]
            if scen.quantum:
                q = scen.quantum
                assert abs(got - q * math.floor(c / q + 0.5)) <= q
            else:
                assert abs(got - c) <= 1e-12 * max(1.0, abs(c))
    return int((~rec.decided).sum())


def test_a_run_does_not_depend_on_its_batch_mates():
    jobs = [Job("gaussian-orientation", start_index=i % 5, seed=i, duration_s=120.0,
                controller_settings={"epsilon": 0.05 * (i % 3)}) for i in range(40)]
    together = run_jobs(jobs)
    alone = [run_jobs([j])[0] for j in jobs[::7]]
    assert alone == together[::7]
    assert run_jobs(jobs) == together  # and it is deterministic


def test_mixed_jobs_are_grouped_and_returned_in_order():
    jobs = [Job(name, start_index=i % 5, seed=i, duration_s=60.0,
                controller_settings={"filter_window": 1 + i % 2}, interval_s=(1.5, 0.5)[i % 3 == 0])
            for i, name in enumerate(list(NAMES) * 4)]
    seen = []
    results = run_jobs(jobs, progress=lambda done, total, job: seen.append((done, total, job)))
    assert [r["scenario"] for r in results] == [j.scenario for j in jobs]
    assert [r["seed"] for r in results] == [j.seed for j in jobs]
    assert [d for d, _, _ in seen] == list(range(1, len(jobs) + 1))
    assert sorted(id(j) for _, _, j in seen) == sorted(id(j) for j in jobs)
    for job, r in zip(jobs, results):
        assert r == run_jobs([job])[0]


def test_robots_with_different_filter_windows_share_a_batch_and_replay():
    from sim.batch import plan_batches

    jobs = [Job("light-profile", start_index=i % 5, seed=i, duration_s=40.0, interval_s=0.5,
                controller_settings={"filter_window": 2 + i % 5, "epsilon": 0.2}) for i in range(30)]
    assert len(plan_batches(jobs)) == 1
    check_replay(jobs)
