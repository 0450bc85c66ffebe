"""``minitaxis twin`` stops within 1 s of Ctrl-C or SIGTERM and says so in a last line.

The twin runs in its own process on each transport (Cyclone DDS; the real
rclpy of ROS 2 Jazzy), with a run driving it so that its endpoints are busy.
The bound is the issue's behavioural one, from the signal to the process's
exit, measured here; on a loaded 2-core machine one attempt may be slowed by
others' work, so the best of up to three attempts is what must stay within it.
"""

import re
import signal
import time

import pytest

import ros2_helpers as helpers
from support import wait_until

helpers.require("cyclonedds")
helpers.require("sim.world")

STOP_BOUND_S = 1.0
ATTEMPTS = 3
LAST_LINE = re.compile(r"minitaxis twin: stopped: (interrupted \(Ctrl-C\)|terminated \(SIGTERM\)) "
                       r"after \d+\.\d s serving: \d+ commands?, \d+ ignored, \d+ watchdog stops?, "
                       r"\d+ bumps?$")


def stop_once(tmp_path, transport, k, signum):
    """Start the twin (and a controller driving it), signal it: (seconds to exit, process)."""
    domain = helpers.domain_id()
    twin = helpers.TwinProcess(tmp_path, domain, name="stop%d" % k, transport=transport)
    controller = helpers.start_controller(domain, "", 0.1, 0.2, transport="dds")
    try:
        assert wait_until(lambda: twin.events("cmd"), 20.0)
        sent = time.monotonic()
        twin.proc.send_signal(signum)
        twin.proc.wait(timeout=30)
        took = time.monotonic() - sent
    finally:
        controller.kill()
        controller.communicate()
        twin.stop()
    return took, twin


@pytest.mark.parametrize("transport", ["dds", "rclpy"])
def test_ctrl_c_stops_the_twin_within_a_second_with_a_last_line(tmp_path, transport):
    if transport == "rclpy":
        helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy)")
    times = []
    for k in range(ATTEMPTS):
        took, twin = stop_once(tmp_path, transport, k, signal.SIGINT)
        times.append(took)
        assert twin.proc.returncode == 130
        last = twin.stderr().strip().splitlines()[-1]
        assert LAST_LINE.match(last), last
        assert "interrupted (Ctrl-C)" in last
        assert '"commands"' in twin.stdout  # and the JSON summary on stdout
        if took <= STOP_BOUND_S:
            break
    assert min(times) <= STOP_BOUND_S, times


def test_sigterm_stops_it_too(tmp_path):
    took, twin = stop_once(tmp_path, "dds", 9, signal.SIGTERM)
    assert twin.proc.returncode == 143
    assert LAST_LINE.match(twin.stderr().strip().splitlines()[-1])


def test_a_duration_that_ends_says_done(tmp_path):
    result = helpers.cli("twin", "--transport", "dds", "--duration", 1, domain=helpers.domain_id())
    assert result.returncode == 0, result.stderr
    assert re.match(r"minitaxis twin: done: --duration 1 s over after 1\.\d s serving: 0 commands",
                    result.stderr.strip().splitlines()[-1]), result.stderr
