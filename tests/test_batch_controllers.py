"""Every controller's batch form against its scalar controller.

Exact: ``run_batch(jobs, record=True)`` records, per robot and slot, the
readings (two for Braitenberg), the uniforms and the command. Fed to the
scalar controller one robot at a time (a bump skips the decision, as
``run_loop`` does), they must give the same phases, states, actions and
commands, bit for bit, with per-robot settings, intervals and durations in one
batch.

Statistical: whole runs on both engines (different random streams), per
controller: the share that reached the zone within binomial noise (two-proportion
z-test, ``|z| < 4.5``) and each engine's arrival median inside the other's 99.9 %
bootstrap interval.
"""

import math
import random

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

from minitaxis import controllers as registry
from minitaxis.errors import BadReading
from minitaxis.motion import Motion
from sim.batch import RunFailed, run_batch, run_jobs as batch_engine
from sim.compare import bootstrap_median
from sim.engine import Job, run_jobs as scalar_engine
from sim.scenarios import NAMES
from support import Replay, bits

BASELINES = ("run-tumble", "random-walk", "extremum-seeking", "braitenberg")


def own_settings(name, rng):
    if name == "random-walk":
        return {"p_stop": float(rng.uniform(0.0, 1.0)), "p_go": float(rng.uniform(0.0, 1.0))}
    if name == "extremum-seeking":
        return {"speed": float(rng.uniform(0.05, 0.3)), "amplitude": float(rng.uniform(0.1, 1.5)),
                "frequency": float(rng.choice([0.5, 1.5, 3.0])),
                "gain": float(rng.uniform(1.0, 300.0)), "washout": float(rng.uniform(0.1, 10.0)),
                "relative": int(rng.integers(0, 2)),
                "interval": float(rng.choice([0.1, 0.2]))}
    if name == "braitenberg":
        own = {"speed": float(rng.uniform(0.05, 0.3)), "gain": float(rng.uniform(0.1, 20.0)),
               "interval": float(rng.choice([0.3, 0.5]))}
        if rng.uniform() < 0.5:  # the vehicle-3 brake (a batch mixes braking and plain 2b)
            own["brake"] = float(10.0 ** rng.uniform(-2.0, 1.0))
        return own
    return {}


@st.composite
def batches(draw, name):
    scen = draw(st.sampled_from(NAMES))
    n = draw(st.sampled_from([1, 3, 40, 150]))
    seed0 = draw(st.integers(0, 10 ** 6))
    rng = np.random.default_rng(seed0)
    jobs = []
    for i in range(n):
        own = own_settings(name, rng) if rng.uniform() < 0.7 else {}
        lo, hi = sorted(rng.uniform(0.5, 1.9, 2))
        motion = {"active_speed": float(rng.uniform(0.05, 0.306)),
                  "heading_noise": float(rng.uniform(0.0, 0.5)),
                  "turn_rate_min": float(lo), "turn_rate_max": float(hi)}
        interval = registry.get(name).interval(own, float(rng.choice([0.5, 1.0, 1.5])))
        jobs.append(Job(scen, start_index=int(rng.integers(0, 5)), seed=seed0 + i,
                        duration_s=float(rng.choice([5.0, 12.0, 20.5])), interval_s=interval,
                        motion_settings=motion if name in ("run-tumble", "random-walk") else {},
                        controller=name, controller_settings=own))
    return jobs


def replay(jobs):
    """Replay every robot through its scalar controller; the number of skipped decisions."""
    results, rec = run_batch(jobs, record=True)
    for i, job in enumerate(jobs):
        src, msrc = Replay(), Replay()
        motion = Motion(msrc, **job.motion_settings)
        ctrl = registry.get(job.controller).build(src, motion, dict(job.controller_settings))
        decided = 0
        for k in range(rec.decided.shape[0]):
            if not rec.decided[k, i]:
                continue
            decided += 1
            if job.controller == "random-walk":
                src.values = [float(rec.u_switch[k, i])]
            if job.controller in ("run-tumble", "random-walk"):
                msrc.values = [float(rec.u_rate[k, i]), float(rec.u_sign[k, i])]
            if job.controller == "braitenberg":
                ctrl.act((float(rec.left[k, i]), float(rec.right[k, i])))
            else:
                ctrl.act(float(rec.reading[k, i]))
            assert not src.values and not msrc.values
            assert (ctrl.phase, ctrl.state, ctrl.action) == (
                int(rec.phase[k, i]), int(rec.state[k, i]), int(rec.action[k, i])), (i, k)
            assert bits(ctrl.linear) == bits(rec.v[k, i]), (i, k)
            assert bits(ctrl.angular) == bits(rec.w[k, i]), (i, k)
            if job.controller == "extremum-seeking":
                assert bits(ctrl.xi) == bits(rec.xi[k, i])
        assert results[i]["decisions"] == decided
    return int((~rec.decided).sum())


@pytest.mark.parametrize("name", BASELINES)
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                 HealthCheck.data_too_large,
                                                                 HealthCheck.function_scoped_fixture])
@given(data=st.data())
def test_every_baseline_replays_bit_for_bit_through_its_scalar_controller(name, data):
    replay(data.draw(batches(name)))


@pytest.mark.parametrize("name", BASELINES)
def test_bumped_baselines_replay_too(name):
    own = {} if name not in ("extremum-seeking", "braitenberg") else {"interval": 0.25}
    jobs = [Job("angled-lamp", start_index=i % 5, seed=i, duration_s=40.0,
                interval_s=registry.get(name).interval(own, 0.5), controller=name,
                controller_settings=own) for i in range(60)]
    assert replay(jobs) > 0


def test_one_batch_holds_every_interval_and_duration():
    jobs = [Job("gaussian-position", start_index=i % 5, seed=i, duration_s=(30.0, 47.3, 5.0)[i % 3],
                interval_s=(0.5, 1.5, 0.7, 2.9)[i % 4], controller_settings={"epsilon": 0.1 * (i % 4)})
            for i in range(48)]
    together = batch_engine(jobs)
    for job, r in zip(jobs[::5], together[::5]):
        assert batch_engine([job])[0] == r
        assert r["decisions"] == len([k for k in range(1000)
                                      if k * job.interval_s < job.duration_s - 1e-9])


# -- statistics --------------------------------------------------------------------------

RUNS = 200
DURATION_S = 300.0
# extremum seeking decides every 0.1 s (the scalar engine's slow case) and every run of it
# arrives within 30 s in the light profile: 60 s runs see the same arrivals
SHORTER_S = {"extremum-seeking": 60.0}
CASES = [("learner", "gaussian-orientation"), ("learner:active-penalty", "light-profile"),
         ("learner:filter", "gaussian-orientation"), ("learner:decay", "angled-lamp"),
         ("learner:stay-explore", "light-profile"), ("run-tumble", "gaussian-position"),
         ("random-walk", "angled-lamp"), ("extremum-seeking", "light-profile"),
         ("braitenberg", "gaussian-orientation"), ("braitenberg", "light-profile")]
# per case, own settings over the variant's: Braitenberg's brake at a non-default value
OWN = {("braitenberg", "light-profile"): {"speed": 0.25, "brake": 1.0}}


def _jobs(name, scenario):
    entry = registry.get(name)
    duration = SHORTER_S.get(name, DURATION_S)
    own = entry.merged(OWN.get((name, scenario)))
    return [Job(scenario, start_index=i % 5, seed=i, duration_s=duration,
                interval_s=entry.interval(own, 1.5), controller_settings=own,
                controller=name) for i in range(RUNS)]


def _arrivals(results):
    return [math.inf if r["arrival_s"] is None else r["arrival_s"] for r in results]


@pytest.mark.parametrize("name, scenario", CASES)
def test_whole_runs_agree_with_the_scalar_engine(name, scenario):
    jobs = _jobs(name, scenario)
    scalar, batch = scalar_engine(jobs), batch_engine(jobs)
    assert all(r["engine"] == "batch" for r in batch) and scalar[0]["engine"] == "scalar"
    p1 = sum(r["arrival_s"] is not None for r in scalar) / RUNS
    p2 = sum(r["arrival_s"] is not None for r in batch) / RUNS
    pooled = (p1 + p2) / 2
    se = math.sqrt(max(pooled * (1 - pooled), 1e-12) * 2.0 / RUNS)
    assert abs(p1 - p2) <= 0.01 or abs(p1 - p2) / se < 4.5, (p1, p2)
    a, b = _arrivals(scalar), _arrivals(batch)
    ma, lo_a, hi_a = bootstrap_median(a, 2000, random.Random(1), level=0.999)
    mb, lo_b, hi_b = bootstrap_median(b, 2000, random.Random(2), level=0.999)
    assert lo_a <= mb <= hi_a and lo_b <= ma <= hi_b, ((ma, lo_a, hi_a), (mb, lo_b, hi_b))


# -- bad input ---------------------------------------------------------------------------

@pytest.mark.parametrize("kernel", ["numpy", "numba"])
def test_a_non_finite_reading_names_the_run_and_keeps_the_others(kernel, monkeypatch):
    from sim import batch_kernel, batch_world

    if kernel == "numba" and not batch_kernel.available():
        pytest.skip("numba is not installed")
    monkeypatch.setenv("MINITAXIS_KERNEL", kernel)
    if kernel == "numpy":
        orig = batch_world.BatchSensor.read

        def read(self, world, normals):
            out = orig(self, world, normals)
            if len(out) > 3:
                out = out.copy()
                out[3] = np.nan  # the fourth robot's sensor fails
            return out

        monkeypatch.setattr(batch_world.BatchSensor, "read", read)
    else:
        from sim.batch_kernel import read as loops

        orig = loops.Readers.read

        def read(self, x, y, c, s, gid, normals, turn, out):
            orig(self, x, y, c, s, gid, normals, turn, out)
            if len(out) > 3:
                out[3] = np.nan  # the fourth robot's sensor fails

        monkeypatch.setattr(loops.Readers, "read", read)
    jobs = [Job("gaussian-orientation", start_index=i % 5, seed=i, duration_s=30.0,
                controller="extremum-seeking", interval_s=0.1) for i in range(8)]
    with pytest.raises(RunFailed) as caught:
        batch_engine(jobs)
    err = caught.value
    assert isinstance(err, BadReading)
    assert "extremum-seeking in gaussian-orientation from start 3 with seed 3" in str(err)
    assert "\n" not in str(err)
    assert err.failed == [3]
    assert [r is None for r in err.results] == [i == 3 for i in range(8)]
    monkeypatch.undo()
    alone = batch_engine([jobs[0]])[0]
    assert err.results[0] == alone


def test_scenarios_that_share_a_geometry_share_a_batch():
    from sim.batch import plan_batches

    jobs = [Job(name, start_index=i % 5, seed=i, duration_s=25.0, interval_s=0.5,
                controller="braitenberg", scenario_settings=settings_)
            for i, (name, settings_) in enumerate(
                [("gaussian-orientation", {}), ("light-profile", {}),
                 ("gaussian-position", {"noise": 0.3}), ("angled-lamp", {})] * 6)]
    batches = plan_batches(jobs)
    assert len(batches) == 1  # the lamp's arena and peak are per robot
    together = batch_engine(jobs)
    assert [r["scenario"] for r in together] == [j.scenario for j in jobs]
    for job, r in zip(jobs[::3], together[::3]):
        assert batch_engine([job])[0] == r
