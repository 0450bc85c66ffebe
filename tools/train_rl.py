#!/usr/bin/env python3
"""Deep RL on the environments: DQN and PPO with a reading history, beside the tabular learner,
on the held-out rooms (the thesis's deep-Q question, section 6.1, answered with numbers).

Usage (needs ``pip install -e '.[rl]'`` in the clone: stable-baselines3 and a CPU torch)::

    python tools/train_rl.py                              # PPO 200k, DQN 100k steps
    python tools/train_rl.py --ppo-steps 20000 --dqn-steps 10000 --episodes 40   # a look

Training: ``minitaxis/Phototaxis-v0`` in the room ``random-starts`` (the thesis's lamp in
a walled 10 m x 10 m room, random starts 3-7 m away: not a held-out room), observation
``history`` (the last 8 readings / the room's brightest, and the phase), action ``phase``
(passive or active, through the project's motion primitives), reward ``potential`` (the
change of the reading: the shaped thesis reward pays an agent free to choose its phase
for never turning, so the networks get the reward that telescopes to "end bright"),
300 s episodes, on :class:`sim.envs.sb3.PhototaxisSB3VecEnv` (``--envs`` robots), SB3's
default hyper-parameters (DQN: an update every step, 30 % of the steps exploring; no tuning), seed
``--seed``.

Evaluation: every room of ``sim/data/rooms/heldout/``, ``--episodes`` runs of 800 s each
(the study's duration) from the room's random starts, the networks deterministic, on
the vector environment seeded ``10_000 + seed`` (starts and noise unseen in training);
the tabular learner (``minitaxis sim``'s default controller and settings) on the batch
engine with seeds ``10_000 ..``. Cells: reached n/N [95 % Wilson interval], the arrival
median over the runs that arrived, the median retention. The outcome is the simulator's
metrics, whatever the reward.
"""

import argparse
import glob
import json
import os
import statistics
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

from sim.intervals import format_count  # noqa: E402

TRAIN = dict(room="random-starts", obs="history", action="phase", reward="potential",
             history=8, duration_s=300.0)
EVAL_DURATION_S = 800.0
HELDOUT = sorted(glob.glob(str(ROOT / "sim" / "data" / "rooms" / "heldout" / "*.toml")))


def train(algo, steps, envs, seed):
    """A trained SB3 model and its wall time, s."""
    from stable_baselines3 import DQN, PPO

    from sim.envs.sb3 import PhototaxisSB3VecEnv

    import torch

    torch.set_num_threads(1)
    venv = PhototaxisSB3VecEnv(envs, **TRAIN)
    venv.seed(seed)
    t = time.perf_counter()
    if algo == "PPO":
        model = PPO("MlpPolicy", venv, seed=seed, verbose=0, device="cpu")
    else:
        model = DQN("MlpPolicy", venv, seed=seed, verbose=0, device="cpu",
                    learning_starts=1000, exploration_fraction=0.3, train_freq=1)
    model.learn(total_timesteps=steps)
    return model, time.perf_counter() - t


def evaluate_model(model, path, episodes, seed):
    from sim.envs.vector import PhototaxisVectorEnv

    kw = dict(TRAIN, room=path, duration_s=EVAL_DURATION_S)
    env = PhototaxisVectorEnv(episodes, **kw)
    obs, _ = env.reset(seed=10_000 + seed)
    for _ in range(env.max_episode_steps):
        action, _ = model.predict(obs, deterministic=True)
        obs, _, term, trunc, info = env.step(action)
    return list(info["outcome"])


def evaluate_learner(path, episodes):
    from sim.batch import run_jobs
    from sim.engine import Job

    name = Path(path).stem
    jobs = [Job(name, seed=10_000 + k, duration_s=EVAL_DURATION_S,
                scenario_settings={"room": path}) for k in range(episodes)]
    return run_jobs(jobs)


def cell(rows):
    arrivals = [r["arrival_s"] for r in rows if r["arrival_s"] is not None]
    ret = [r["retention"] for r in rows if r["retention"] is not None]
    return "%s, %s, %s" % (format_count(len(arrivals), len(rows)),
                          "%.0f s" % statistics.median(arrivals) if arrivals else "n.r.",
                          "%.0f %%" % (100 * statistics.median(ret)) if ret else "-")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ppo-steps", type=int, default=200_000, help="PPO's training steps")
    parser.add_argument("--dqn-steps", type=int, default=100_000, help="DQN's training steps")
    parser.add_argument("--envs", type=int, default=16, help="robots trained at once")
    parser.add_argument("--episodes", type=int, default=100, help="runs per held-out room")
    parser.add_argument("--seed", type=int, default=0, help="training seed")
    parser.add_argument("--json", help="also write the rows to this new file (never "
                        "overwritten)")
    args = parser.parse_args(argv)
    for name in ("ppo_steps", "dqn_steps", "envs", "episodes"):
        if getattr(args, name) < 1:
            parser.error("--%s=%r is invalid: expected an integer >= 1"
                         % (name.replace("_", "-"), getattr(args, name)))
    if args.json and os.path.lexists(args.json):
        parser.error("--json %s exists: expected a new file (it is never overwritten)"
                     % args.json)
    print("command: python tools/train_rl.py %s\n" % " ".join(argv if argv is not None
                                                              else sys.argv[1:]))
    results, walls = {}, {}
    for algo, steps in (("PPO", args.ppo_steps), ("DQN", args.dqn_steps)):
        print("training %s for %d steps on %d robots ..." % (algo, steps, args.envs),
              flush=True)
        model, wall = train(algo, steps, args.envs, args.seed)
        walls[algo] = wall
        print("  %.0f s wall" % wall, flush=True)
        t = time.perf_counter()
        results[algo] = {Path(p).stem: evaluate_model(model, p, args.episodes, args.seed)
                         for p in HELDOUT}
        print("  evaluated in %.0f s" % (time.perf_counter() - t), flush=True)
    t = time.perf_counter()
    results["learner"] = {Path(p).stem: evaluate_learner(p, args.episodes) for p in HELDOUT}
    walls["learner (evaluation)"] = time.perf_counter() - t
    rooms = [Path(p).stem for p in HELDOUT]
    print("\n(cells: reached n/N [95 %% Wilson], arrival median of the arrived, median "
          "retention; %d runs of %g s per room)\n" % (args.episodes, EVAL_DURATION_S))
    width = max(len(r) for r in rooms)
    names = ("learner", "PPO", "DQN")
    print("| %-*s | %s |" % (width, "held-out room", " | ".join(names)))
    print("|%s|%s" % ("-" * (width + 2), "---|" * len(names)))
    for room in rooms:
        print("| %-*s | %s |" % (width, room, " | ".join(cell(results[c][room])
                                                        for c in names)))
    total = {c: [r for room in rooms for r in results[c][room]] for c in names}
    print("| %-*s | %s |" % (width, "all", " | ".join(cell(total[c]) for c in names)))
    print("\nwall time: %s" % ", ".join("%s %.0f s" % kv for kv in walls.items()))
    if args.json:
        with open(args.json, "x", encoding="utf-8") as f:
            json.dump({"args": vars(args), "wall_s": walls, "results": results}, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
