"""A tuning trial of several robots in one room: every run a swarm run, every robot scored.

The same objective as for one robot (:func:`sim.tune.objective.score`), over
every robot of every run: per room the share of robots that reached the
target's zone times the median retention of those that did, minus the tie
term. The runs are the single-robot trial's (the same rooms, start slots and
seeds), each with ``robots`` robots sharing as ``share`` says
(:func:`sim.swarm.run_swarm`; on the batch engine, :func:`sim.batch_swarm.run_swarm_jobs`,
all the trial's runs in one batch, or several trials' together:
:func:`sim.tune.objective.evaluate_many`); robot 1 starts where the single robot would:
with ``starts="random"`` every robot from tuning's ring on its stream
(:mod:`sim.tune.starts`), never where ``sim``/``compare --robots`` start, with
``listed`` from the room's starts.
"""

from minitaxis import controllers as registry
from sim import presets
from sim.swarm import SwarmJob, run_swarm
from sim.swarm_stats import flat_robots

__all__ = ["simulate_team", "team_jobs", "check_fit"]


def team_jobs(task, scens):
    """The :class:`sim.swarm.SwarmJob` s of ``task``'s trial (``task["swarm"]``: ``robots``,
    ``share``, ``team``, ``network``) in the rooms ``scens`` (name -> Room)."""
    specs = [(name, dict(s)) for name, s in task["scenarios"]]
    controller = task["controller"]
    own, motion, interval = registry.get(controller).split(task["settings"])
    runs = presets.plan([controller], scens, task["seeds"], task["seed"], task["duration"],
                        interval, None, motion, dict(specs), {controller: own} if own else {})
    team = task["swarm"]
    rule = "tune" if task.get("starts", "random") == "random" else "room"
    return [SwarmJob(job, team["robots"], team["share"], dict(team["team"]),
                     dict(team["network"]), starts=rule) for job in runs]


def check_fit(task, scens):
    """``BadParameter`` (one line naming the room, the start slot and the seed) unless every
    run of ``task`` places its robots (:func:`sim.swarm.check_fit`): checked before a study
    is touched."""
    from sim.swarm import check_fit as fits

    fits(team_jobs(task, scens), scens)


def simulate_team(task, scens, check=None):
    """Every robot's result row of ``task``'s swarm runs (:func:`team_jobs`) in the rooms
    ``scens`` (name -> Room); ``check()`` is called before each run (it raises to stop the
    trial)."""
    sjobs = team_jobs(task, scens)
    if task.get("engine") == "batch":  # every run of the trial in one batch
        from sim.batch_swarm import run_swarm_jobs

        if check is not None:
            check()
        return flat_robots(run_swarm_jobs(sjobs))
    rows = []
    for sjob in sjobs:
        if check is not None:
            check()
        rows.append(run_swarm(sjob, scens[sjob.job.scenario]))
    return flat_robots(rows)
