"""The compiled kernel (numba, optional) gives the numpy code's results, bit for bit.

Whole batches run twice, with ``MINITAXIS_KERNEL=numba`` and without: the
result rows must be equal (every metric, pose and count), for every controller,
scenarios that share a batch (one arena and peak per robot), per-robot intervals
and durations, walls and bumps, and for a batch of 2,048 robots or more (the
series sine and cosine).
"""

import pytest

from sim import batch_kernel
from sim.batch import run_jobs
from sim.engine import Job
from sim.scenarios import NAMES

pytestmark = pytest.mark.skipif(not batch_kernel.available(), reason="numba is not installed")


def _both(jobs, monkeypatch):
    monkeypatch.setenv("MINITAXIS_KERNEL", "numba")
    assert batch_kernel.enabled()
    fast = run_jobs(jobs)
    monkeypatch.setenv("MINITAXIS_KERNEL", "numpy")
    assert not batch_kernel.enabled()
    return fast, run_jobs(jobs)


@pytest.mark.parametrize("controller, interval", [("learner", 1.5), ("extremum-seeking", 0.1),
                                                  ("braitenberg", 0.5), ("random-walk", 0.7)])
def test_the_kernel_gives_the_numpy_results_bit_for_bit(controller, interval, monkeypatch):
    jobs = [Job(name, start_index=i % 5, seed=i, duration_s=(60.0, 47.5)[i % 2],
                interval_s=interval * (1.0 + 0.5 * (i % 3)), controller=controller)
            for name in NAMES for i in range(12)]
    fast, slow = _both(jobs, monkeypatch)
    assert fast == slow
    assert sum(r["bumps"] for r in slow) > 0 or controller == "random-walk"


def test_the_kernel_agrees_on_a_large_batch_too(monkeypatch):
    jobs = [Job("angled-lamp" if i % 2 else "gaussian-orientation", start_index=i % 5, seed=i,
                duration_s=30.0, interval_s=1.0) for i in range(2100)]
    fast, slow = _both(jobs, monkeypatch)
    assert fast == slow
