"""What ``minitaxis run`` records and publishes beside its log: ``--bag DIR`` and ``/diagnostics``.

:class:`Outputs` is used by :mod:`minitaxis.cli.run_cmd` at four points:

1. :meth:`Outputs.plan` with the other options (a ``--bag`` that exists is refused: a
   bag is the run's own output, never overwritten);
2. :meth:`Outputs.open` once the log is open: the bag is created and proven
   writable before anything moves (:class:`hal.ros2.bag.BagRecorder`);
3. :meth:`Outputs.attach` once the drive is open: the diagnostics start
   (:mod:`hal.ros2.diagnostics`, on the run's ROS 2 transport) and the loop's
   recorder is wrapped, so that the log row, the bag's messages and the
   diagnostics see one pose per decision (:class:`PoseSnapshot`), with
   signals held;
4. :meth:`Outputs.finish` after the drive is stopped and closed: the stop is
   recorded, the last diagnostics say how the run ended, the bag is closed (a
   bag that holds no decision is removed, so the same command can run again).

Neither output can keep the robot moving: the drive is stopped by the loop and
by ``run`` before :meth:`Outputs.finish` runs, and a failure of either output
ends the run (the bag) or only the diagnostics, never the stop.
"""

import os

from minitaxis.errors import BadReading, SensorError, UsageError

DIAGNOSTICS_MODES = ("auto", "on", "off")


def add_options(parser) -> None:
    """``--bag`` and ``--diagnostics``."""
    from minitaxis.cli.options import add_group

    add_group(parser, "bag and diagnostics", (
        ("--bag", dict(metavar="DIR", help=(
            "also record the run as a ROS 2 bag (rosbag2, MCAP storage) in DIR, which must "
            "not exist: cmd_vel, odom, the reading (/minitaxis/reading), each decision "
            "(/minitaxis/decision) and /diagnostics; readable after a crash; 'minitaxis "
            "report DIR' reads it (needs the bag extra: pip install -e '.[bag]' in the "
            "clone)"))),
        ("--diagnostics", dict(choices=DIAGNOSTICS_MODES, default="auto", help=(
            "publish diagnostic_msgs/DiagnosticArray on /diagnostics at 1 Hz (sensor, "
            "odometry, battery, controller; OK/WARN/ERROR/STALE): auto (default) when the "
            "run speaks ROS 2 already (drive create3 or sensor ros:), on (also for a bench "
            "run; a transport that cannot carry it is an error), off"))),
    ))


class PoseSnapshot:
    """One pose per decision: :meth:`take` reads the drive's odometry once, and every
    :meth:`pose` until the next :meth:`take` returns that same pose (the log's row and
    the bag's odometry then agree). :attr:`odom` is the :class:`hal.ros2.messages.Odom`."""

    def __init__(self, source):
        self.source = source
        self.odom = None

    def take(self):
        from hal.ros2 import messages

        odometry = getattr(self.source, "odometry", None)
        odom = odometry()[0] if callable(odometry) else None
        if odom is None:
            x, y, heading = self.source.pose()  # its own error when there is no pose yet
            odom = messages.Odom(None, x, y, heading, 0.0, 0.0)
        self.odom = odom
        return odom

    def pose(self):
        odom = self.odom if self.odom is not None else self.take()
        return odom.x, odom.y, odom.heading


class _Observed:
    """The loop's recorder, then the observers, for one decision with signals held."""

    def __init__(self, recorder, guard, snapshot, observers):
        self.recorder = recorder
        self.guard = guard
        self.snapshot = snapshot
        self.observers = observers

    def __call__(self, t, reading, controller, hazard):
        with self.guard.held():
            if self.snapshot is not None:
                self.snapshot.take()
            self.recorder(t, reading, controller, hazard)
            t += getattr(self.recorder, "offset", 0.0)  # the log's time
            for observe in self.observers:
                observe(t, reading, controller, hazard)


class Outputs:
    """The bag and the diagnostics of one run (see the module docstring)."""

    def __init__(self, args, err):
        self.args = args
        self.err = err
        self.bag = None
        self.monitor = None
        self.publisher = None
        self.drive = None
        self.snapshot = None
        self.provenance = ""  # the log's comment lines, for the bag's custom_data

    def plan(self) -> None:
        """Refuse a ``--bag`` that exists or cannot be made (before anything opens)."""
        path = self.args.bag
        if path is None:
            return
        if not path.strip():
            raise UsageError("--bag %r is empty: expected a directory name" % (path,))
        if os.path.lexists(path):
            raise UsageError("--bag %r exists: a bag is the run's own output and is never "
                             "overwritten; choose a new directory" % (path,))
        parent = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(parent):
            raise UsageError("--bag %r: the folder %r does not exist" % (path, parent))

    def open(self, stack) -> None:
        """Create the bag (with ``--bag``); a bag left with no decision is removed on exit."""
        if self.args.bag is None:
            return
        try:
            from hal.ros2 import bag
        except ImportError as e:  # pragma: no cover - the module imports nothing optional
            raise UsageError(str(e))
        try:
            import rosbags  # noqa: F401
        except ImportError:
            from hal.optional_packages import needs

            raise UsageError(needs("--bag", "rosbags", "bag"))
        topics = self._drive_topics()
        try:
            self.bag = bag.BagRecorder(self.args.bag, cmd_vel=topics.get("cmd_vel", "/cmd_vel"),
                                       odom=topics.get("odom"), provenance=self.provenance)
        except bag.BagError as e:
            raise UsageError(str(e))
        except OSError as e:
            raise UsageError("cannot write the bag %r: %s" % (self.args.bag, e.strerror or e))
        stack.callback(self._discard_if_empty)

    def _drive_topics(self):
        """The drive's cmd_vel and odom topics, from its spec (before it opens)."""
        spec = self.args.drive
        if spec == "none":
            return {"cmd_vel": "/cmd_vel"}
        from hal.ros2 import names, session

        try:
            ns = session.drive_namespace(spec)
        except ValueError as e:
            raise UsageError(str(e))
        return {"cmd_vel": names.topic("cmd_vel", ns), "odom": names.topic("odom", ns)}

    def attach(self, run, drive, pose, recorder):
        """Start the diagnostics; ``(pose source for the log, recorder for the loop)``."""
        self.drive = drive
        self.snapshot = PoseSnapshot(pose) if pose is not None else None
        observers = []
        transport = self._diagnostics_transport()
        if transport is not None or self.bag is not None:
            from hal.ros2.diagnostics import DiagnosticsPublisher, RunMonitor

            self.monitor = RunMonitor(self.args.sensor, self.args.drive, run.interval,
                                      drive=drive, controller=_controller_name(self.args))
            observers.append(self.monitor.decision)
            sinks = [self.bag.diagnostics] if self.bag is not None else []
            self.publisher = DiagnosticsPublisher(self.monitor, transport, sinks, err=self.err)
        if self.bag is not None:
            observers.append(self._record)
        if not observers and self.snapshot is None:
            return pose, recorder
        return (self.snapshot or pose), _Observed(recorder, run.guard, self.snapshot, observers)

    def _diagnostics_transport(self):
        """The run's ROS 2 transport for /diagnostics, or None (see ``--diagnostics``)."""
        mode = getattr(self.args, "diagnostics", "auto")
        sensors = getattr(self.args, "sensors", None) or [self.args.sensor]
        ros = self.args.drive.startswith("create3") or any(s.startswith("ros:") for s in sensors)
        if mode == "off" or (mode == "auto" and not ros):
            return None
        from hal.ros2 import messages, session
        from hal.specs import ros2_plugin

        ros2_plugin("--diagnostics")
        shared = session.usage(session.transport_for, self.args)
        why = shared.unavailable(messages.DIAGNOSTICS)
        if why is None:
            return shared
        shared.close()
        if mode == "on":
            raise UsageError("--diagnostics on, but %s" % why)
        session.note("diagnostics: %s is not published: %s" % (messages.DIAGNOSTICS_TOPIC, why),
                     self.err)
        return None

    def _record(self, t, reading, controller, hazard):
        drive = self.drive
        if hazard is not None:
            command = (0.0, 0.0)
        elif hasattr(drive, "current"):
            command = drive.current
        else:
            command = (controller.linear, controller.angular)
        odom = self.snapshot.odom if self.snapshot is not None else None
        try:
            self.bag.decision(t, reading, controller, hazard, odom, command)
        except OSError as e:
            raise OSError(e.errno, "cannot write the bag %r: %s"
                          % (self.args.bag, e.strerror or e))

    def finish(self, status, reason, error) -> int:
        """After the drive's stop: record it, send the last diagnostics, close the bag."""
        if self.monitor is not None:
            if status in (0, 130, 143):
                self.monitor.ended(reason)
            else:
                part = "sensor" if isinstance(error, (SensorError, BadReading)) else "controller"
                self.monitor.ended(reason, fault=reason, part=part)
        if self.bag is not None and self.drive is not None and self.bag.decisions:
            try:
                self.bag.stopped()
            except OSError as e:
                print("minitaxis run: cannot write the bag %r: %s" % (self.args.bag, e),
                      file=self.err)
                status = status or 1
        if self.publisher is not None:
            self.publisher.close()
            self.publisher = None
        return self._close_bag(status)

    def _close_bag(self, status):
        bag = self.bag
        if bag is None or bag.closed:
            return status
        if not bag.decisions:
            self._discard_if_empty()
            return status
        try:
            bag.close()
            print("minitaxis run: bag %s: %d decisions" % (self.args.bag, bag.decisions),
                  file=self.err)
        except OSError as e:
            print("minitaxis run: closing the bag %r failed: %s (it stays readable up to its "
                  "last decision)" % (self.args.bag, e), file=self.err)
            status = status or 1
        return status

    def _discard_if_empty(self):
        """Remove the bag this run made if it holds no decision (nothing was recorded)."""
        bag = self.bag
        if bag is None or bag.closed or bag.decisions:
            return
        try:
            bag.close()
        except OSError:
            pass
        for name in os.listdir(bag.path):
            if name in ("metadata.yaml", bag.path.name + ".mcap"):
                os.remove(os.path.join(bag.path, name))
        try:
            os.rmdir(bag.path)
        except OSError:
            return
        print("minitaxis run: no decision was taken: removed the empty bag %s"
              % (self.args.bag,), file=self.err)


def _controller_name(args):
    """The controller's name for the diagnostics (``run --controller``, else the learner)."""
    return getattr(args, "controller", None) or "learner"
