"""End to end: ``minitaxis run --drive create3 --sensor ros:/light --duration 30`` against the twin.

Three processes, real DDS on loopback: the twin, the run (learner, the Create 3
adapter, the ROS light sensor) and this test, which reads the run's log and the
twin's event record afterwards. 30 s is the issue's figure: long enough for
the learner to move the robot around, short enough for CI.
"""

import json
import math

import pytest

import ros2_helpers as helpers  # noqa: E402
from run_support import rows as log_rows  # noqa: E402

helpers.require("cyclonedds")
helpers.require("sim.world")
helpers.require("minitaxis.cli.run_cmd")

DURATION_S = 30
INTERVAL_S = 0.5


def test_run_against_the_twin_moves_the_robot_and_fills_the_log(tmp_path):
    domain = helpers.domain_id()
    log = tmp_path / "run.csv"
    with helpers.TwinProcess(tmp_path, domain, "--namespace", "/robot_1") as twin:
        result = helpers.cli("run", "--drive", "create3:/robot_1", "--sensor", "ros:/light",
                             "--duration", DURATION_S, "--interval", INTERVAL_S,
                             "--transport", "dds", "--log", log, domain=domain, timeout=120)
        assert result.returncode == 0, result.stderr
        end = twin.events("cmd")[-1]
        twin.stop()
    summary = json.loads(twin.stdout)
    rows = log_rows(log)  # the rows after the log's provenance (# lines)
    # the log filled: one row per decision of the 30 s
    assert len(rows) == int(DURATION_S / INTERVAL_S)
    decided = [r for r in rows if r["reading"]]
    paused = [r for r in rows if not r["reading"]]
    assert len(decided) >= len(rows) // 2
    assert all(r["hazard"] == "bump" for r in paused)  # a wall met: logged, learning paused
    assert len(paused) <= 3 * summary["bumps"]  # ... only while the reflex backs off (0.75 s)
    assert all(math.isfinite(float(r["reading"])) for r in decided)
    assert {r["phase"] for r in decided} == {"0", "1"}  # the learner used both phases
    # the robot moved: the logged odometry travels, and it agrees with the twin's own world
    xy = [(float(r["x"]), float(r["y"])) for r in rows]
    path = sum(math.dist(a, b) for a, b in zip(xy, xy[1:]))
    assert path > 0.5, "the robot travelled only %.2f m" % path
    assert summary["commands"] >= DURATION_S * 10  # kept alive at >= 10 Hz all along
    assert summary["watchdog_stops"] == 0  # never stopped for want of a command
    # the run's way out stopped the robot: the last commands were zeros, and it stayed put
    assert (end["linear"], end["angular"]) == (0.0, 0.0)
    assert (summary["final"]["x"], summary["final"]["y"]) == pytest.approx((end["x"], end["y"]))
    assert "normal end after %d decisions" % len(decided) in result.stderr
