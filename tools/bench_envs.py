#!/usr/bin/env python3
"""Throughput of the vector environment on the batch engine beside a SyncVectorEnv of the
same environment, measured in one run, as robot-steps per second and their ratio.

Usage::

    python tools/bench_envs.py                  # N = 256, both configurations
    python tools/bench_envs.py --envs 64 --steps 100

Per configuration: ``gym.make_vec("minitaxis/Phototaxis-v0", num_envs=N,
vectorization_mode=...)`` with ``"vector_entry_point"`` (:class:`sim.envs.vector.
PhototaxisVectorEnv`) and ``"sync"`` (Gymnasium's SyncVectorEnv of N ``gym.make``
environments, the scalar engine's world, with make's default wrappers), and the
SyncVectorEnv of N unwrapped environments as a second baseline; the same random
actions, ``--steps`` steps after a reset, the best of ``--repeat`` rounds
(interleaved), by the wall clock and by this process's CPU time (both, for a machine
shared with other jobs). Configurations: the thesis's modes in
``gaussian-orientation`` (open plane), and a reading history with phase actions in
``random-starts`` (walls, bumps).
The issue's target: at least 10x at N = 256.
"""

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import sim.envs  # noqa: E402,F401

CONFIGS = (
    ("thesis modes, open plane", dict(scenario="gaussian-orientation")),
    ("history + phase, walls", dict(room="random-starts", obs="history", action="phase")),
)


def _make(kind, n, kwargs):
    if kind == "vector":
        return gym.make_vec(sim.envs.ENV_ID, num_envs=n, vectorization_mode="vector_entry_point",
                            **kwargs)
    if kind == "sync":
        return gym.make_vec(sim.envs.ENV_ID, num_envs=n, vectorization_mode="sync", **kwargs)
    return gym.vector.SyncVectorEnv([lambda: sim.envs.PhototaxisEnv(**kwargs)] * n)


def _time(env, actions):
    """``(wall s, CPU s)`` of the steps after a reset."""
    env.reset(seed=0)
    t, c = time.perf_counter(), time.process_time()
    for a in actions:
        env.step(a)
    return time.perf_counter() - t, time.process_time() - c


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=256, help="robots (N)")
    parser.add_argument("--steps", type=int, default=200, help="steps timed per round")
    parser.add_argument("--repeat", type=int, default=3, help="rounds (the best counts)")
    args = parser.parse_args(argv)
    for name in ("envs", "steps", "repeat"):
        if getattr(args, name) < 1:
            parser.error("--%s=%r is invalid: expected an integer >= 1" % (name, getattr(args,
                                                                                     name)))
    n = args.envs
    load = "load average %.2f at the start; " % os.getloadavg()[0] \
        if hasattr(os, "getloadavg") else ""
    print("N = %d, %d steps, best of %d; %s%d cores (python tools/bench_envs.py %s)\n"
          % (n, args.steps, args.repeat, load, os.cpu_count() or 1,
             " ".join(sys.argv[1:] if argv is None else argv)))
    print("| configuration | engine | robot-steps/s | ratio | per CPU second | CPU ratio |")
    print("|---|---|---:|---:|---:|---:|")
    for label, kwargs in CONFIGS:
        envs = dict((kind, _make(kind, n, kwargs)) for kind in ("vector", "sync", "bare"))
        space = envs["vector"].action_space
        space.seed(0)
        actions = [space.sample() for _ in range(args.steps)]
        best = dict((k, float("inf")) for k in envs)
        cpu = dict(best)
        for _ in range(args.repeat):
            for kind, env in envs.items():
                wall, used = _time(env, actions)
                best[kind] = min(best[kind], wall)
                cpu[kind] = min(cpu[kind], used)
        rate = dict((k, n * args.steps / v) for k, v in best.items())
        per_cpu = dict((k, n * args.steps / max(v, 1e-9)) for k, v in cpu.items())
        names = {"vector": "PhototaxisVectorEnv (batch)", "sync": "SyncVectorEnv of gym.make",
                 "bare": "SyncVectorEnv, unwrapped"}
        for kind in ("vector", "sync", "bare"):
            first = kind == "vector"
            print("| %s | %s | %.0f | %s | %.0f | %s |" % (
                label, names[kind], rate[kind],
                "1" if first else "%.1fx" % (rate["vector"] / rate[kind]), per_cpu[kind],
                "1" if first else "%.1fx" % (per_cpu["vector"] / per_cpu[kind])))
        for env in envs.values():
            env.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
