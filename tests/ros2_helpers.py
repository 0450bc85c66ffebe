"""Helpers for the ROS 2 tests: loopback-only Cyclone DDS, own domain ids, twin processes.

- :data:`LOOPBACK_URI`: a Cyclone DDS configuration that uses only the loopback
  interface with unicast discovery, so the tests work on a machine without a
  network and never talk to (or disturb) a robot on the LAN.
- :func:`domain_id`: a domain id of this test run's own (derived from the pid),
  so parallel runs do not see each other's robots.
- :func:`serving_twin`: a twin served by a thread of this process, on a given transport.
- :class:`TwinProcess`: ``minitaxis twin`` in another process, with its event
  record (``--record``) parsed for assertions.
- :func:`start_controller`: a process that drives the robot with the real
  adapter and holds the command (to be killed by a test).
- :func:`hide`: make packages unimportable in this process, as if not installed;
  ``cli(..., hidden=("cyclonedds",))`` does the same in the child process.
- :data:`LOOPBACK_ENV`: the same for rclpy (Fast DDS: ``ROS_AUTOMATIC_DISCOVERY_RANGE=
  LOCALHOST``) and its log files out of ``~/.ros``; set in this process on import
  (so every rclpy the tests start stays on loopback) and in every child's environment.
- :data:`STAND_IN`, :func:`start_stand_in`: a Create 3 stand-in written on real rclpy
  (not on minitaxis), for the dds transport to drive across vendors.
- :func:`require` / :func:`require_tool`: a module or command the tests need;
  missing, the tests skip, except under CI (``$CI`` set, as CI services do),
  where they fail: a broken install must not turn CI green by skipping.
"""

import contextlib
import csv
import importlib
import itertools
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time

import pytest

LOOPBACK_URI = (
    "<CycloneDDS><Domain Id='any'>"
    "<General><Interfaces><NetworkInterface name='lo'/></Interfaces>"
    "<AllowMulticast>false</AllowMulticast></General>"
    "<Discovery><ParticipantIndex>auto</ParticipantIndex>"
    "<MaxAutoParticipantIndex>40</MaxAutoParticipantIndex>"
    "<Peers><Peer Address='127.0.0.1'/></Peers></Discovery>"
    "</Domain></CycloneDDS>")

LOOPBACK_ENV = {
    "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",  # rclpy (Jazzy): discovery on this host only
    "ROS_LOG_DIR": os.path.join(tempfile.gettempdir(), "minitaxis-tests-ros-log"),
}
for _name, _value in LOOPBACK_ENV.items():
    os.environ[_name] = _value
os.environ.pop("ROS_LOCALHOST_ONLY", None)  # Jazzy warns about it; the range above replaces it

MAIN = "import sys; from minitaxis.cli import main; sys.exit(main(sys.argv[1:]))"
HIDING_MAIN = ("import sys; sys.modules.update(dict.fromkeys(%r)); "
               "from minitaxis.cli import main; sys.exit(main(sys.argv[1:]))")
_USERS = {"cyclonedds": ("hal.ros2.dds", "hal.ros2.msgs", "hal.ros2.dds_types"),
          "rclpy": ("hal.ros2.rclpy_transport",)}  # our modules importing a package
_offsets = itertools.count()


def in_ci(environ=None):
    """Whether ``$CI`` is set to something other than empty, ``0`` or ``false``."""
    value = (os.environ if environ is None else environ).get("CI", "")
    return value.strip().lower() not in ("", "0", "false", "no")


def missing(what):
    """Skip (the whole module, if called at import) because ``what`` is missing; under CI fail."""
    if in_ci():
        pytest.fail("%s, and $CI is set: the test environment is incomplete (these tests "
                    "would otherwise be skipped silently)" % what, pytrace=False)
    pytest.skip(what, allow_module_level=True)


def require(name, hint="pip install -e '.[test]'"):
    """``import name`` and return the module; if that fails, :func:`missing`."""
    try:
        return importlib.import_module(name)
    except ImportError as e:
        missing("%s cannot be imported (%s; %s)" % (name, e, hint))


def require_tool(path, name, hint):
    """``path`` of the command ``name`` (None when not found): returned, or :func:`missing`."""
    if path is None:
        missing("the `%s` command is missing (%s)" % (name, hint))
    return path


@contextlib.contextmanager
def serving_twin(tr, pose=(0.6, 3.0, 180.0), namespace="/robot_1", scenario="angled-lamp"):
    """A :class:`hal.ros2.twin.Twin` on transport ``tr`` served by a thread of this process
    while the ``with`` lasts (the transport stays the caller's to close)."""
    from sim.scenarios import scenario as make_scenario
    from hal.ros2.twin import Twin

    served = Twin(tr, make_scenario(scenario), pose, namespace=namespace)
    stop = threading.Event()
    thread = threading.Thread(target=served.run, kwargs={"stop": stop}, daemon=True)
    thread.start()
    try:
        yield served
    finally:
        stop.set()
        thread.join(5)


def domain_id():
    """A fresh domain id (0..232) for this process: pid-based, different on every call.

    Under pytest-xdist each worker draws from its own residue class (worker k of n: ids
    k, k + n, ...), so two workers of one run never share a domain."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0")[2:])
    return (os.getpid() * 7 + next(_offsets) * 31) % (233 // workers) * workers + worker


def env(domain=None):
    """The environment for a child process: loopback DDS, the domain id, unbuffered output,
    and faulthandler on (a child stopped with SIGABRT prints every thread's stack)."""
    out = dict(os.environ, CYCLONEDDS_URI=LOOPBACK_URI, PYTHONUNBUFFERED="1",
               PYTHONFAULTHANDLER="1", **LOOPBACK_ENV)
    out.pop("RMW_IMPLEMENTATION", None)
    if domain is not None:
        out["ROS_DOMAIN_ID"] = str(domain)
    return out


def cli(*argv, domain, timeout=120, hidden=(), extra_env=None, **kw):
    """``minitaxis ARGV`` in a child process, waited for; a CompletedProcess.

    ``hidden``: packages the child cannot import (as if they were not installed);
    ``extra_env``: variables added to the child's environment.
    """
    main = HIDING_MAIN % (list(hidden),) if hidden else MAIN
    return subprocess.run([sys.executable, "-c", main] + [str(a) for a in argv],
                          env=dict(env(domain), **(extra_env or {})), capture_output=True,
                          text=True, timeout=timeout, **kw)


def spawn(*argv, domain):
    """``minitaxis ARGV`` started in a child process (not waited for): a Popen."""
    return subprocess.Popen([sys.executable, "-c", MAIN] + [str(a) for a in argv],
                            env=env(domain), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def communicate_all(procs, timeout):
    """``[(stdout, stderr)]`` of the spawned ``procs``, each waited for up to ``timeout`` s.
    A child still running then is stopped with SIGABRT, so that its stderr ends with every
    thread's stack (faulthandler, :func:`env`), and the test fails with that stack."""
    outs = []
    for p in procs:
        try:
            outs.append(p.communicate(timeout=timeout))
        except subprocess.TimeoutExpired:
            p.send_signal(signal.SIGABRT)
            try:
                _, err = p.communicate(timeout=30)
            finally:
                for q in procs:
                    if q.poll() is None:
                        q.kill()
            raise AssertionError("%r still ran after %g s; its stderr, with its threads' "
                                 "stacks:\n%s" % (p.args[3:], timeout, err[-6000:]))
    return outs


def hide(monkeypatch, *packages):
    """Make ``packages`` unimportable in this process until the test ends (as if they were
    not installed), and forget our modules that had imported them."""
    for name in list(sys.modules):
        if name.split(".")[0] in packages:
            monkeypatch.setitem(sys.modules, name, None)
    for package in packages:
        monkeypatch.setitem(sys.modules, package, None)
        for user in _USERS.get(package, ()):
            monkeypatch.delitem(sys.modules, user, raising=False)


class TwinProcess:
    """``minitaxis twin`` running in another process; read its record with :meth:`events`."""

    def __init__(self, tmp_path, domain, *extra, name="twin", transport="dds"):
        self.domain = domain
        self.record = tmp_path / ("%s-record.csv" % name)
        self.stderr_path = tmp_path / ("%s-stderr.txt" % name)
        self._stderr = open(self.stderr_path, "w")
        self.proc = subprocess.Popen(
            [sys.executable, "-c", MAIN, "twin", "--transport", transport,
             "--domain-id", str(domain),
             "--record", str(self.record)] + [str(a) for a in extra],
            env=env(domain), stdout=subprocess.PIPE, stderr=self._stderr, text=True)
        self.stdout = None
        deadline = time.monotonic() + 30
        while not self._started():
            if self.proc.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError("the twin did not start: %s" % self.stderr())
            time.sleep(0.05)

    def _started(self):
        return any(e["event"] == "start" for e in self.events())

    def stderr(self):
        return self.stderr_path.read_text()

    def events(self, kind=None):
        """The record's rows as dicts (time, linear, ... as floats), optionally of one kind."""
        if not self.record.exists():
            return []
        with open(self.record, newline="") as f:
            rows = list(csv.DictReader(f))
        out = []
        for row in rows:
            if row.get("heading") is None:  # a line being written
                continue
            parsed = {"event": row["event"]}
            for key in ("time", "linear", "angular", "x", "y", "heading"):
                parsed[key] = float(row[key]) if row[key] else None
            if kind is None or parsed["event"] == kind:
                out.append(parsed)
        return out

    def stop(self):
        """SIGTERM, wait; returns the exit status (and keeps stdout, the JSON summary)."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        try:
            self.stdout, _ = self.proc.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.stdout, _ = self.proc.communicate()
        self._stderr.close()
        return self.proc.returncode

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


CONTROLLER = """
import sys, time
from hal.ros2 import transport
from hal.ros2.create3 import Create3Drive
domain, ns, v, w = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
drive = Create3Drive(transport.open_transport(sys.argv[5], domain), ns)
drive.command(v, w)
print("moving", flush=True)
time.sleep(120)  # the keep-alive holds the command until this process is killed
"""


def start_controller(domain, namespace, linear, angular, transport="dds"):
    """A process driving the twin at ``(linear, angular)`` over ``transport``; returns once
    it is moving."""
    proc = subprocess.Popen([sys.executable, "-c", CONTROLLER, str(domain), namespace or "/",
                             str(linear), str(angular), transport], env=env(domain),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "moving":
        proc.kill()
        raise RuntimeError("controller failed: %s %s" % (line, proc.stderr.read()))
    return proc


STAND_IN = """
import sys, threading, time
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry

WATCHDOG_S = 0.5
domain, ns, record = int(sys.argv[1]), sys.argv[2].rstrip("/"), open(sys.argv[3], "w")
context = Context()
rclpy.init(context=context, domain_id=domain)
node = Node("create3_stand_in", context=context)
state = {"v": 0.0, "w": 0.0, "at": None, "x": 0.0, "t": time.monotonic()}
lock = threading.Lock()


def log(t, event, v, w):
    record.write("%.6f,%s,%r,%r\\n" % (t, event, v, w))
    record.flush()


def on_cmd(msg):
    now = time.monotonic()
    with lock:
        state.update(v=msg.linear.x, w=msg.angular.z, at=now)
        log(now, "cmd", msg.linear.x, msg.angular.z)


def tick():
    now = time.monotonic()
    with lock:
        if state["at"] is not None and now - state["at"] > WATCHDOG_S and state["v"]:
            log(state["at"] + WATCHDOG_S, "watchdog", 0.0, 0.0)
            state.update(v=0.0, w=0.0)
        state["x"] += state["v"] * (now - state["t"])
        state["t"] = now
        msg = Odometry()
        msg.header.frame_id, msg.child_frame_id = "odom", "base_link"
        msg.header.stamp = node.get_clock().now().to_msg()
        msg.pose.pose.position.x = state["x"]
        msg.twist.twist.linear.x, msg.twist.twist.angular.z = state["v"], state["w"]
    odom.publish(msg)


node.create_subscription(Twist, ns + "/cmd_vel", on_cmd, 10)
odom = node.create_publisher(Odometry, ns + "/odom", qos_profile_sensor_data)
node.create_timer(0.05, tick)
executor = SingleThreadedExecutor(context=context)
executor.add_node(node)
print("ready", flush=True)
while context.ok():
    executor.spin_once(timeout_sec=0.05)
"""
"""A Create 3 stand-in on plain rclpy (Fast DDS): subscribes ``<ns>/cmd_vel``, publishes
``<ns>/odom`` at 20 Hz, stops 0.5 s after the last command (the robot's watchdog), and
records ``time,event,linear,angular`` rows (``cmd``, ``watchdog``) in a file."""


def start_stand_in(domain, namespace, record):
    """The :data:`STAND_IN` process, once it is ready; read ``record`` with :func:`rows`."""
    proc = subprocess.Popen([sys.executable, "-c", STAND_IN, str(domain), namespace or "/",
                             str(record)], env=env(domain), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    line = proc.stdout.readline()
    if line.strip() != "ready":
        proc.kill()
        raise RuntimeError("the stand-in failed: %s %s" % (line, proc.stderr.read()))
    return proc


def rows(record, kind=None):
    """The stand-in's record as ``(time, event, linear, angular)`` tuples."""
    if not os.path.exists(record):
        return []
    out = []
    with open(record) as f:
        for line in f:
            parts = line.strip().split(",")
            if len(parts) == 4 and (kind is None or parts[1] == kind):
                out.append((float(parts[0]), parts[1], float(parts[2]), float(parts[3])))
    return out
