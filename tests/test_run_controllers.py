"""Every controller of the registry through ``minitaxis run`` against the twin, on both transports.

One parametrised test, one case per controller (``minitaxis compare``'s list: the
learner, its variants and every baseline), each run twice: once over Cyclone DDS,
once over the real rclpy (ROS 2 Jazzy, Fast DDS), each time in a process of its
own against a twin in another process (a twin per lane, namespace ``/laneN``,
with its light topic and a pair of light topics for the controller that reads
two sensors; the twins of a transport share a domain id of their own and are
kept for the whole module). Each run starts from the controller's shipped tuned
preset; afterwards its log must say what ran (the provenance lines) and hold
its decisions, its checkpoint must name the controller, and ``/diagnostics``,
heard from this process, must have carried the controller's name and phase.

To keep it cheap the runs are short (a few decisions) and :data:`LANES`
controllers run at once on each transport (a run spends most of its two or three
seconds starting and discovering, not computing): the 18 runs take about 15 s.
"""

import math
import threading
import time

import pytest

import ros2_helpers as helpers
from support import wait_until

helpers.require("cyclonedds")
helpers.require("sim.world")
helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy: x86_64 Linux, "
                         "CPython 3.10-3.12)")

from minitaxis import __version__, checkpoint, controllers  # noqa: E402
from hal.ros2 import contract, messages, transport  # noqa: E402
from run_support import provenance, rows  # noqa: E402

TRANSPORTS = ("dds", "rclpy")
LANES = 3  # controllers run at once per transport, each against a twin of its own
RUN_S = 4.0  # each run this long: a new rclpy participant can take seconds to discover the
# listener, and a status published before it has does not reach it (the last one included)
INTERVAL_S = 0.25  # for every controller whose own interval is not shorter


def pace(entry):
    """``(interval, steps)`` of ``entry``'s run: its own interval where that is shorter
    than :data:`INTERVAL_S` (extremum seeking's 0.1 s), and steps to last :data:`RUN_S`."""
    own = entry.interval() if entry.own_interval else None
    interval = own if own is not None and own <= INTERVAL_S else INTERVAL_S
    return interval, int(math.ceil(RUN_S / interval - 1e-9))


def lane_topics(lane):
    ns = "/lane%d" % lane
    return ns, ns + "/light", (ns + "/light/left", ns + "/light/right")


def start_twins(tmp_path_factory, kind, domain):
    """The :data:`LANES` twins of transport ``kind``'s runs, started at once."""
    twins = [None] * LANES
    errors = []

    def start(lane):
        ns, light, pair = lane_topics(lane)
        try:
            twins[lane] = helpers.TwinProcess(
                tmp_path_factory.mktemp("twin-%s-%d" % (kind, lane)), domain, "--namespace", ns,
                "--light-topic", light, "--pair-topics", ",".join(pair))
        except Exception as e:  # said below, after the others are up (and stopped)
            errors.append(e)
    threads = [threading.Thread(target=start, args=(lane,)) for lane in range(LANES)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    if errors:
        for twin in twins:
            if twin is not None:
                twin.stop()
        raise errors[0]
    return twins


def argv(entry, kind, lane, out):
    ns, light, pair = lane_topics(lane)
    sensors = ["--sensor", "ros:" + light]
    if entry.sensors == 2:
        sensors = ["--sensor", "ros:" + pair[0], "--sensor", "ros:" + pair[1]]
    interval, steps = pace(entry)
    paced = [] if interval != INTERVAL_S else ["--interval", INTERVAL_S]
    stem = out / ("%s-%s" % (entry.name.replace(":", "-"), kind))
    return ["run", "--drive", "create3:" + ns, *sensors, "--controller", entry.name,
            "--steps", steps, *paced, "--transport", kind, "--seed", 7,
            "--log", str(stem) + ".csv", "--checkpoint", str(stem) + ".json"]


@pytest.fixture(scope="module")
def runs(tmp_path_factory, module_loopback):
    """Every controller run on both transports: ``{(name, kind): (status, stderr, log,
    checkpoint, sensors)}``, and per transport the ``/diagnostics`` arrays heard."""
    out = tmp_path_factory.mktemp("runs")
    domains = dict((kind, helpers.domain_id()) for kind in TRANSPORTS)
    heard = dict((kind, []) for kind in TRANSPORTS)
    opened = []
    try:
        for kind in TRANSPORTS:
            # heard on the wire by a Cyclone DDS reader for both transports' runs (the
            # rclpy runs' statuses cross vendors, as a ROS tool on the robot would hear them)
            tr = transport.open_transport("dds", domains[kind])
            opened.append(tr)
            tr.subscribe(messages.DIAGNOSTICS_TOPIC, messages.DIAGNOSTICS, contract.RELIABLE,
                         heard[kind].append)
            opened.extend(start_twins(tmp_path_factory, kind, domains[kind]))
        results = {}
        names = list(controllers.NAMES)
        for first in range(0, len(names), LANES):
            procs = {}
            for lane, name in enumerate(names[first:first + LANES]):
                entry = controllers.get(name)
                for kind in TRANSPORTS:
                    cmd = argv(entry, kind, lane, out)
                    procs[name, kind] = (helpers.spawn(*cmd, domain=domains[kind]), cmd)
            for key, (proc, cmd) in procs.items():
                try:
                    _, err = proc.communicate(timeout=120)
                finally:
                    if proc.poll() is None:
                        proc.kill()
                log, ck = cmd[cmd.index("--log") + 1], cmd[cmd.index("--checkpoint") + 1]
                sensors = [cmd[i + 1] for i, a in enumerate(cmd) if a == "--sensor"]
                results[key] = (proc.returncode, err, log, ck, sensors)
        yield results, heard
    finally:
        for thing in reversed(opened):
            (thing.close if hasattr(thing, "close") else thing.stop)()


def controller_status(array):
    return next(s for s in array.statuses if s.name == "minitaxis: controller")


@pytest.mark.parametrize("name", controllers.NAMES)
def test_every_controller_runs_against_the_twin_over_both_transports(runs, name):
    results, heard = runs
    entry = controllers.get(name)
    for kind in TRANSPORTS:
        status, err, path, ck, sensors = results[name, kind]
        assert status == 0, (kind, err)
        assert "normal end after" in err
        log = rows(path)
        decided = [r for r in log if not r["hazard"]]
        steps = pace(entry)[1]
        assert 1 <= len(decided) <= steps and len(log) >= steps
        assert all(r["x"] and r["y"] for r in log)  # the twin's odometry in every row
        if not entry.has_actions:
            assert all(r["action"] == "0" for r in decided)
        (block,) = provenance(path)
        info = block.info
        assert info["controller"] == name and info["version"] == __version__
        assert info["sensor"] == sensors and len(sensors) == max(entry.sensors, 1)
        assert info["drive"].startswith("create3:/lane") and info["seed"] == 7
        assert set(info["settings"]) == set(entry.own_names())  # all it runs with, no other
        data = checkpoint.load(ck)
        assert data["controller"]["name"] == name == data["run"]["controller"]
        assert data["decisions"] == len(decided)
        # /diagnostics carried the controller's name and the phase it chose last
        last = decided[-1]["phase"]

        def said():
            return any(dict(controller_status(a).values).get("controller") == name
                       and "stopped" in controller_status(a).message
                       and dict(controller_status(a).values)["phase"].startswith(last)
                       for a in heard[kind])
        own = [controller_status(a) for a in heard[kind]
               if dict(controller_status(a).values).get("controller") == name]
        assert wait_until(said, 5.0), (kind, last, len(own), own[-2:])
