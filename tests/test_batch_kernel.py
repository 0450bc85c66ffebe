"""The compiled kernel (numba, optional) gives the numpy code's results, bit for bit.

Whole batches run twice, with ``MINITAXIS_KERNEL=numba`` and ``numpy``: the
result rows must be equal (every metric, pose and count), for every controller
of the registry (each learner variant, each with its tuned-like per-robot
settings), scenarios that share a batch (one arena and peak per robot),
per-robot intervals and durations, walls and bumps, rooms whose fields or
sensor models have no loop (several lamps, a recorded spread, decoys) in the
same batch as fields with one, and a batch of 2,048 robots or more (the series
sine and cosine). ``auto`` picks the loops only once a process has asked for
enough slots.
"""

import random
from pathlib import Path

import pytest

from minitaxis import controllers as registry
from sim import batch_kernel
from sim.batch import plan_batches, run_jobs
from sim.engine import Job
from sim.scenarios import NAMES

pytestmark = pytest.mark.skipif(not batch_kernel.available(), reason="numba is not installed")

ROOMS = Path(__file__).resolve().parent.parent / "sim" / "data" / "rooms"


def _both(jobs, monkeypatch):
    monkeypatch.setenv("MINITAXIS_KERNEL", "numba")
    assert batch_kernel.enabled()
    fast = run_jobs(jobs)
    monkeypatch.setenv("MINITAXIS_KERNEL", "numpy")
    assert not batch_kernel.enabled() and not batch_kernel.use_for(10 ** 9)
    return fast, run_jobs(jobs)


def _drawn(entry, rng, names):
    """Settings ``names`` drawn from the entry's search space (per robot, as a tuning
    batch's)."""
    out = {}
    for r in entry.space():
        if r.setting.name in names:
            value = rng.uniform(r.low, r.high)
            out[r.setting.name] = int(round(value)) if r.scale == "int" else value
    return out


@pytest.mark.parametrize("name", registry.NAMES)
def test_every_controller_gives_the_numpy_results_bit_for_bit(name, monkeypatch):
    entry = registry.get(name)
    rng = random.Random(name)
    jobs = []
    motion_names = ("active_speed", "turn_rate_min", "turn_rate_max")
    for i in range(40):
        own = _drawn(entry, rng, entry.setting_names) if i % 3 else {}
        motion = _drawn(entry, rng, motion_names) if entry.uses_motion and i % 2 else {}
        if motion:
            motion["turn_rate_min"], motion["turn_rate_max"] = sorted(
                (motion["turn_rate_min"], motion["turn_rate_max"]))
        interval = entry.interval(own, 1.5 * (1.0 + 0.5 * (i % 3)))
        jobs.append(Job(NAMES[i % len(NAMES)], start_index=i % 5, seed=i, controller=name,
                        duration_s=(60.0, 47.5)[i % 2] if interval > 0.2 else 20.0,
                        interval_s=interval, controller_settings=entry.merged(own),
                        motion_settings=motion))
    fast, slow = _both(jobs, monkeypatch)
    assert fast == slow
    assert sum(r["bumps"] for r in slow) > 0 or entry.sensors == 0


def test_rooms_without_a_loop_share_the_batch_and_agree(monkeypatch):
    rooms = sorted(str(p) for p in ROOMS.glob("*.toml")) + \
        sorted(str(p) for p in (ROOMS / "heldout").glob("*.toml"))
    jobs = [Job("room", start_index=0, seed=i, duration_s=40.0, interval_s=0.5,
                scenario_settings={"room": room}) for i, room in enumerate(rooms * 3)]
    fast, slow = _both(jobs, monkeypatch)
    assert fast == slow
    assert any(len(chunk) > 1 for chunk, _ in plan_batches(jobs))  # rooms mixed in a batch


def test_the_kernel_agrees_on_a_large_batch_too(monkeypatch):
    jobs = [Job("angled-lamp" if i % 2 else "gaussian-orientation", start_index=i % 5, seed=i,
                duration_s=30.0, interval_s=1.0) for i in range(2100)]
    fast, slow = _both(jobs, monkeypatch)
    assert fast == slow


def test_auto_loads_the_loops_only_for_enough_slots_of_small_batches(monkeypatch):
    from sim.batch_kernel import jit

    monkeypatch.delenv("MINITAXIS_KERNEL", raising=False)
    monkeypatch.setattr(jit, "_LOADED", set())
    monkeypatch.setattr(jit, "_ASKED", [0])
    assert batch_kernel.mode() == "auto"
    assert not batch_kernel.use_for(batch_kernel.AUTO_SLOTS - 10)
    assert batch_kernel.use_for(10)  # the process has now asked for enough
    monkeypatch.setattr(jit, "_ASKED", [0])
    jit._LOADED.add("a module")  # once loaded, every call takes them
    assert batch_kernel.use_for(1)
    assert not batch_kernel.use_for(1, batch_kernel.AUTO_MAX_ROBOTS + 1)  # numpy's size
    monkeypatch.setenv("MINITAXIS_KERNEL", "numba")
    assert batch_kernel.use_for(1, 10 ** 6)
    monkeypatch.setenv("MINITAXIS_KERNEL", "numpy")
    assert not batch_kernel.use_for(10 ** 9)
