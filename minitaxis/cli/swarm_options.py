"""Several robots in one room: ``--robots``, ``--share`` and the team's settings, for sim, compare
and tune.

``--robots N`` puts N robots in each run's room (:mod:`sim.swarm`); ``--share
MODE`` is the sharing mode (:mod:`minitaxis.sharing`: none, best-reading,
q-average, q-best); the team's and the network's settings are ``--param``
names (:data:`TEAM_SETTINGS`: ``period_s``, ``merge_every``,
``team_timeout_s``, ``comm_range_m``, ``drop_rate``, ``latency_s``), which
only apply with ``--robots``. :func:`plan` checks them; :func:`swarm_jobs`
turns a command's single-robot jobs into swarm jobs with the same seed layout
(run ``k`` from start slot ``i`` gets seed ``--seed + i * --seeds + k``;
robot 1 starts where the single robot would).
"""

import dataclasses

from minitaxis.errors import BadParameter, UsageError

MAX_ROBOTS = 64


def team_settings():
    """Every team and network :class:`~minitaxis.setting.Setting`, in order."""
    from minitaxis import sharing
    from sim import comm

    return sharing.SETTINGS + comm.SETTINGS


def team_names():
    """The names of :func:`team_settings`."""
    return tuple(s.name for s in team_settings())


def add_options(parser, what="each run"):
    """``--robots N`` and ``--share MODE``."""
    from minitaxis import sharing
    from minitaxis.cli.options import add_group

    return add_group(parser, "several robots in one room", (
        ("--robots", dict(metavar="N", help=(
            "put N robots (1..%d) in %s's room, each its own controller and random streams, "
            "on one clock; bodies of radius 0.17 m never overlap (a contact is a bump for "
            "both); random starts, or one listed pose per robot; --engine batch runs them on "
            "the batch swarm (every sharing mode and controller; compare's default, sim's "
            "and tune's on request), the drive watchdog on the scalar one"
            % (MAX_ROBOTS, what)))),
        ("--share", dict(metavar="MODE", help=(
            "what the robots share (with --robots, 2 or more but for none): %s (default "
            "none); the team's settings "
            "are --param %s" % (", ".join(sharing.MODES), ", ".join(team_names()))))),
    ))


class Team:
    """What ``--robots``/``--share`` and the team's ``--param`` settings ask for:
    ``robots`` (None: one robot, the single-robot study), ``share``, ``team`` and
    ``network`` (the settings given, checked)."""

    def __init__(self, robots, share, team, network):
        self.robots = robots
        self.share = share
        self.team = team
        self.network = network

    @property
    def several(self):
        return self.robots is not None

    def describe(self):
        """The team's part of a command's settings document."""
        from minitaxis import sharing
        from sim import comm

        return {"robots": self.robots, "share": self.share,
                "team": sharing.settings(self.team), "network": comm.settings(self.network)}


def plan(args, settings):
    """``(Team, settings without the team's)``: ``--robots``, ``--share`` and the team's
    ``--param`` names checked (a UsageError names the bad one)."""
    from minitaxis import sharing
    from minitaxis.cli.options import int_option
    from sim import comm

    names = team_names()
    mine = dict((k, settings[k]) for k in settings if k in names)
    rest = dict((k, v) for k, v in settings.items() if k not in names)
    robots = getattr(args, "robots", None)
    share = getattr(args, "share", None)
    if robots is not None:
        robots = int_option("--robots", robots, 1)
        if robots > MAX_ROBOTS:
            raise UsageError("--robots %d is too many: expected 1..%d" % (robots, MAX_ROBOTS))
    if share is not None:
        try:
            sharing.check_mode(share)
        except BadParameter:
            raise UsageError("--share %r is unknown: expected one of %s"
                             % (share, ", ".join(sharing.MODES)))
    if robots is None and (share is not None or mine):
        given = "--share %s" % share if share is not None else "--param %s" % sorted(mine)[0]
        raise UsageError("%s applies to several robots in one room: give --robots N" % given)
    if robots is not None and share is not None:
        try:  # a team of one has no peer to share with
            sharing.check_team(share, robots, ("--share", "--robots"))
        except BadParameter as e:
            raise UsageError(str(e))
    team = dict((k, v) for k, v in mine.items() if k in sharing.NAMES)
    network = dict((k, v) for k, v in mine.items() if k in comm.NAMES)
    try:
        sharing.settings(team)
        comm.settings(network)
    except BadParameter as e:
        raise UsageError(str(e))
    return Team(robots, share or sharing.NONE, team, network), rest


def check_controller(name, team):
    """A UsageError when controller ``name`` cannot run as ``team`` asks: a team-only
    controller alone, or a sharing mode it does not take."""
    from minitaxis import controllers

    entry = controllers.get(name)
    if entry.team_only and not team.several:
        raise UsageError("controller %s needs other robots (it waits at meetings): give "
                         "--robots N" % name)
    if team.share not in entry.sharing:
        raise UsageError("controller %s does not take --share %s: it takes %s"
                         % (name, team.share, ", ".join(entry.sharing)))


def default_controllers(team):
    """The controllers a command runs when none is named: the single-robot ones alone; with
    ``--robots`` every one that takes ``--share``."""
    from minitaxis import controllers

    if not team.several:
        return list(controllers.ALONE)
    return [c.name for c in controllers.CONTROLLERS if team.share in c.sharing]


def swarm_jobs(jobs, team, trace_dir_of=None):
    """One :class:`sim.swarm.SwarmJob` per job of ``jobs`` (their trace paths dropped);
    ``trace_dir_of(job)`` the directory of its robots' traces (None: none written)."""
    from sim.swarm import SwarmJob

    out = []
    for job in jobs:
        out.append(SwarmJob(dataclasses.replace(job, trace_path=None, action_bins=False),
                            robots=team.robots, share=team.share, team=dict(team.team),
                            network=dict(team.network),
                            trace_dir=None if trace_dir_of is None else trace_dir_of(job)))
    return out


def check_fit(jobs, scenarios):
    """A UsageError when a room cannot hold the robots of one of the runs: too many for its
    listed starts, or for its random ones (every run tried, :func:`sim.swarm.check_fit`:
    before any output is written)."""
    from sim.swarm import check_fit as fits

    try:
        fits(jobs, scenarios)
    except BadParameter as e:
        raise UsageError("--robots %d: %s" % (jobs[0].robots, e))
