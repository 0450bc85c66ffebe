"""Helpers shared by the run and probe tests (``minitaxis`` in this process is the ``cli``
fixture of ``conftest.py``).

- :func:`subprocess_cli`: ``minitaxis`` in a child process;
- :func:`rows`, :func:`provenance`: a log's rows (its ``#`` lines skipped, as
  any reader of the CSV does) and its provenance blocks;
- :func:`replay`: an *uninterrupted* run fed the readings of a log, checked
  decision by decision against the log, built from the core alone (not from
  the checkpoint code under test); :func:`replay_baseline` the same for a
  baseline controller, built from its class and the settings the log records;
- :func:`sim_plugin`: a ROS 2 plugin (the ``hal.ros2.plugin`` contract) whose
  drive is the simulator's drive, pose and hazard ports over a walled world,
  for the paths a Create 3 exercises (pose in the log, hazards) without DDS.
"""

import csv
import subprocess
import sys
import types

from minitaxis import checkpoint, seeding
from minitaxis.learner import Learner
from minitaxis.motion import Motion
from minitaxis.params import Params

CLI = [sys.executable, "-c", "import sys; from minitaxis.cli import main; sys.exit(main())"]


def subprocess_cli(argv, out_path, **kwargs):
    """Start ``minitaxis argv`` in a child process, stdout and stderr to ``out_path``."""
    out = open(out_path, "w")
    return subprocess.Popen(CLI + [str(a) for a in argv], stdout=out, stderr=subprocess.STDOUT,
                            **kwargs), out


def rows(path):
    """The log's rows as dicts (its ``#`` comment lines skipped)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def provenance(path):
    """The provenance blocks of the log at ``path`` (:mod:`minitaxis.provenance`)."""
    from minitaxis import provenance as prov

    with open(path, encoding="utf-8") as f:
        comments = [(i, line[1:].rstrip("\n")) for i, line in enumerate(f, 1)
                    if line.startswith("#")]
    return prov.parse(comments)[0]


def decisions(log_rows):
    return [r for r in log_rows if not r["hazard"]]


def replay(log_rows, seed=0, params=None, motion=None):
    """An uninterrupted learner and motion fed the logged readings; asserts every logged
    decision is the one it takes. Returns ``(learner, streams)`` after the last row."""
    streams = {"learner": seeding.stream(seed, "learner"), "motion": seeding.stream(seed, "motion")}
    learner = Learner(Params() if params is None else params, rng=streams["learner"].random)
    mover = Motion(rng=streams["motion"].random, **(motion or {}))
    for i, row in enumerate(decisions(log_rows)):
        mover.command(learner.step(float(row["reading"])))
        got = (learner.phase, learner.state, learner.action, learner.reward)
        logged = (int(row["phase"]), int(row["state"]), int(row["action"]), float(row["reward"]))
        assert got == logged, "decision %d: uninterrupted %r, logged %r" % (i, got, logged)
    return learner, streams


def replay_logged(path):
    """:func:`replay` of the log at ``path`` with the seed and settings its provenance
    records (the learner's and the motion's): ``(learner, streams)``."""
    from minitaxis import motion as motion_mod
    from minitaxis import params as params_mod

    info = provenance(path)[0].info
    settings = info["settings"]
    learner = dict((k, v) for k, v in settings.items() if k in params_mod.NAMES)
    moving = dict((k, v) for k, v in settings.items() if k in motion_mod.NAMES)
    return replay(rows(path), seed=info["seed"], params=Params(**learner), motion=moving)


def assert_checkpoint_is(data, learner, streams):
    """The checkpoint holds exactly this learner and these random streams."""
    assert data["controller"]["state"] == learner.to_dict()
    for name, rng in streams.items():
        assert data["streams"][name] == checkpoint.random_state(rng), name
    assert data["decisions"] == learner.steps


def replay_baseline(cls, log_rows, settings, seed=0, motion=None):
    """An uninterrupted baseline of class ``cls`` (built with its own ``settings``, on the
    run's ``"learner"`` stream when it takes one, over a motion on ``"motion"`` when it has
    one) fed the logged readings; asserts every logged decision. ``(controller,
    streams)`` after the last row."""
    import inspect

    streams = {"learner": seeding.stream(seed, "learner"), "motion": seeding.stream(seed, "motion")}
    takes = inspect.signature(cls.__init__).parameters
    kwargs = dict(settings)
    if "rng" in takes:
        kwargs["rng"] = streams["learner"].random
    if "motion" in takes:
        kwargs["motion"] = Motion(rng=streams["motion"].random, **(motion or {}))
    controller = cls(**kwargs)
    for i, row in enumerate(decisions(log_rows)):
        controller.act(float(row["reading"]))
        got = (controller.phase, controller.state, controller.action, controller.reward)
        logged = (int(row["phase"]), int(row["state"]), int(row["action"]), float(row["reward"]))
        assert got == logged, "decision %d: uninterrupted %r, logged %r" % (i, got, logged)
    return controller, streams


class WorldDrive:
    """The simulator's drive, pose and hazards over one walled world, as one drive.

    Each command first advances the world by :attr:`STEP_S` with the command
    held so far (simulated time, so the robot really moves and meets walls).
    """

    STEP_S = 0.5

    def __init__(self):
        from sim.world import SimDrive, SimHazards, SimPose, World

        self.world = World(x=0.14, heading=0.0, arena=(-0.3, -0.3, 0.3, 0.3))  # at a wall
        self._drive = SimDrive(self.world)
        self._pose = SimPose(self.world)
        self._hazards = SimHazards(self.world)
        self.commands = 0
        self.stops = 0
        self.closed = False
        self.moving_at_close = None

    def command(self, linear_m_s, angular_rad_s):
        self.world.advance(self.world.t + self.STEP_S)
        self._drive.command(linear_m_s, angular_rad_s)
        self.commands += 1

    def stop(self):
        self._drive.stop()
        self.stops += 1

    def pose(self):
        return self._pose.pose()

    def hazard(self):
        return self._hazards.hazard()

    def close(self):
        self.moving_at_close = (self.world.v, self.world.w) != (0.0, 0.0)
        self.closed = True


def sim_plugin():
    """A module honouring the ``hal.ros2.plugin`` contract, backed by the simulator."""
    from sim.fields import GaussianField
    from sim.world import SimSensor

    module = types.ModuleType("hal.ros2.plugin")
    module.drives = []
    module.calls = []

    def add_arguments(parser, sensor=True, drive=True, hazards=None):
        parser.add_argument("--sim-plugin-flag", action="store_true")

    def open_drive(spec, args):
        module.calls.append(("open_drive", spec))
        drive = WorldDrive()
        module.drives.append(drive)
        return drive

    def open_sensor(spec, args):
        module.calls.append(("open_sensor", spec))
        from sim.world import World

        return SimSensor(World(), GaussianField(peak=(1.0, 0.0), noise=0.0))

    def probe_drive(spec, args, out):
        module.calls.append(("probe_drive", spec, args.sim_plugin_flag))
        out.write("simulated drive for %s\n" % spec)
        return 0

    module.add_arguments = add_arguments
    module.open_drive = open_drive
    module.open_sensor = open_sensor
    module.probe_drive = probe_drive
    return module
