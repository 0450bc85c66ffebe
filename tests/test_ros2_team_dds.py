"""Three robots, three processes, two DDS vendors: ``twin --robots 3`` driven by three ``run
--share /team`` processes, on loopback with a domain id of this test's own.

The twin serves ``/robot_1`` .. ``/robot_3`` in one world over Cyclone DDS; robots 1 and 3 run
on the ``dds`` transport (Cyclone DDS), robot 2 on ``rclpy`` (ROS 2 Jazzy's client, Fast
DDS), so the team messages cross vendors both ways. Robot 3 stops early: the others drop it
after the team timeout, say so, and go on. One test (about half a minute): the suite's budget.
"""

import csv
import json
import math
import time

import ros2_helpers as helpers

helpers.require("cyclonedds")
helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy: x86_64 Linux, "
                         "CPython 3.10-3.12)")

from minitaxis.robot import BODY_RADIUS_M, FOOTPRINT_RADIUS_M  # noqa: E402

LONG_S, SHORT_S, TIMEOUT_S = 14, 5, 2


def _run(k, transport, duration, log, domain):
    return helpers.spawn("run", "--drive", "create3:/robot_%d" % k, "--sensor",
                         "ros:/robot_%d/light" % k, "--duration", duration, "--interval", 0.5,
                         "--transport", transport, "--seed", k, "--log", log, "--share", "/team",
                         "--team-timeout", TIMEOUT_S, "--odom-timeout", 20, domain=domain)


def _rows(path):
    """The log's rows (its ``#`` provenance lines skipped)."""
    with open(path, newline="") as f:
        return list(csv.DictReader(line for line in f if not line.startswith("#")))


def test_three_runs_share_a_topic_across_processes_and_vendors(tmp_path):
    domain = helpers.domain_id()
    logs = [tmp_path / ("robot_%d.csv" % k) for k in (1, 2, 3)]
    with helpers.TwinProcess(tmp_path, domain, "--robots", 3, "--namespace", "/robot",
                             "--scenario", "angled-lamp") as twin:
        procs = [_run(1, "dds", LONG_S, logs[0], domain),
                 _run(2, "rclpy", LONG_S, logs[1], domain),
                 _run(3, "dds", SHORT_S, logs[2], domain)]
        outs = helpers.communicate_all(procs, 120)
        twin.stop()
    for p, (_, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert "Traceback" not in err
    errs = [err for _, err in outs]
    for k, err in enumerate(errs, 1):
        others = [j for j in (1, 2, 3) if j != k]
        for j in others:  # every robot heard every other, across the vendors
            assert "team: robot_%d joined" % j in err, err
    for err in errs[:2]:  # robot 3 stopped early: dropped, and the others went on
        assert "robot_3 silent for %g s: dropped from the team" % TIMEOUT_S in err, err
        assert "normal end after" in err
    for log in logs:
        rows = [r for r in _rows(log) if r["reading"]]
        assert rows and list(_rows(log)[0])[-1] == "team_best"
        own = -math.inf
        for r in rows:
            own = max(own, float(r["reading"]))
            assert float(r["team_best"]) >= own - 1e-9
    beyond = [any(float(r["team_best"]) > max(float(q["reading"]) for q in _rows(log)
                                              if q["reading"])
                  for r in _rows(log) if r["reading"]) for log in logs]
    assert sum(beyond) >= 1  # some robot's team knew a better reading than its own
    summary = json.loads(twin.stdout)
    assert [r["namespace"] for r in summary["robots"]] == ["/robot_1", "/robot_2", "/robot_3"]
    assert all(r["commands"] > 0 for r in summary["robots"])
    ends = [(r["final"]["x"], r["final"]["y"]) for r in summary["robots"]]
    assert all(math.dist(a, b) >= 2 * FOOTPRINT_RADIUS_M - 1e-6 for i, a in enumerate(ends)
               for b in ends[:i])
