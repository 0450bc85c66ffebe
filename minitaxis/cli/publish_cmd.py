"""``minitaxis publish-light``: a local light sensor's readings on a ROS 2 topic.

::

    minitaxis publish-light --sensor SPEC [--topic /light] [--rate HZ] [--duration S]
                            [--domain-id N] [--transport auto|dds|rclpy] [sensor options]

The thesis's split: the sensor on the robot's Jetson, the learner on another
machine (``minitaxis run --sensor ros:/light``). Each reading is published as
``sensor_msgs/Illuminance`` (best effort, stamped with this machine's clock)
at ``--rate`` Hz, or as fast as the sensor delivers if that is slower. A
reading that fails (saturation, a timeout) is reported on stderr and not
published, so the subscriber sees a gap and its staleness check decides.
Exit status: 0 (duration over), 1 (the sensor cannot be opened or the
middleware fails), 2 (usage, or an optional package is missing: smbus2,
pyserial, cyclonedds, rclpy), 130 (Ctrl-C), 143 (SIGTERM). A JSON summary is
printed on exit.
"""

import sys
import time

from minitaxis.cli.options import dumps, seconds_option
from minitaxis.errors import UsageError
from minitaxis.cli.signals import StopOnSignal

DEFAULT_RATE_HZ = 10.0  # 5 readings per 0.5 s decision: the newest is at most 0.1 s old
MAX_RATE_HZ = 200.0
MIN_RATE_HZ = 0.01  # one reading every 100 s: slower, a subscriber's staleness check fires
ERROR_REPORT_EVERY_S = 1.0  # at most one stderr line per second about failed reads
EPILOG = ("exit status: 0 duration over; 1 the sensor cannot be opened or the middleware "
          "fails; 2 usage error or an optional package missing (the message names it); "
          "130 Ctrl-C; 143 SIGTERM")


def register(subparsers):
    """Add ``publish-light`` to the subcommands."""
    p = subparsers.add_parser(
        "publish-light", help="publish a local light sensor on a ROS 2 topic",
        description="Read a local light sensor and publish each reading as "
                    "sensor_msgs/Illuminance, for `minitaxis run --sensor ros:TOPIC` elsewhere.",
        epilog=EPILOG)
    p.add_argument("--sensor", required=True, metavar="SPEC",
                   help="the sensor, e.g. tsl2591 or tsl2591:7 (see `minitaxis run --help`)")
    p.add_argument("--topic", default="/light", help="ROS 2 topic (default %(default)s)")
    p.add_argument("--rate", type=float, default=DEFAULT_RATE_HZ, metavar="HZ",
                   help="readings per second, %g to %g (default %%(default)s)"
                        % (MIN_RATE_HZ, MAX_RATE_HZ))
    p.add_argument("--duration", type=float, metavar="S",
                   help="seconds to publish (default: until Ctrl-C)")
    try:
        from hal import specs
    except ImportError:
        specs = None
    if specs is not None:
        specs.add_sensor_options(p)
    from hal.ros2 import plugin

    plugin.add_arguments(p, sensor=False, drive=False)
    p.set_defaults(func=handle)


def handle(args):
    """Publish until the duration is over or a signal; returns the exit status."""
    from hal import specs
    from minitaxis.errors import BadParameter, BadReading, MinitaxisError, SensorError
    from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
    from hal.ros2 import messages, names, transport
    from hal.ros2.light import LightPublisher

    if not (MIN_RATE_HZ <= args.rate <= MAX_RATE_HZ):
        raise UsageError("--rate %r is invalid: expected %g <= HZ <= %g"
                         % (args.rate, MIN_RATE_HZ, MAX_RATE_HZ))
    args.duration = seconds_option("--duration", args.duration)  # finite, > 0
    try:
        topic = names.topic(args.topic)
        domain = names.domain_id(args.domain_id)
    except BadParameter as e:
        raise UsageError(str(e))
    err = sys.stderr
    try:
        sensor = specs.open_sensor(args.sensor, args)
    except SensorError as e:
        print("minitaxis publish-light: sensor %r: %s" % (args.sensor, e), file=err)
        return EXIT_MISSING if isinstance(e, PackageMissing) else 1
    signals = StopOnSignal().install()
    stop = signals.event
    published = failed = 0
    try:
        minimum = getattr(sensor, "min_interval_s", 0.0) or 0.0
        if 1.0 / args.rate < minimum - 1e-9:
            raise UsageError("--rate %g Hz is faster than the sensor's integration time allows "
                             "(%g s): use --rate %g or less" % (args.rate, minimum, 1.0 / minimum))
        try:
            tr = transport.open_transport(args.transport, domain, (messages.ILLUMINANCE,))
        except MinitaxisError as e:
            print("minitaxis publish-light: %s" % e, file=err)
            return EXIT_MISSING if isinstance(e, PackageMissing) else 1
        if transport.choice_line(tr):
            print("minitaxis publish-light: %s" % transport.choice_line(tr), file=err, flush=True)
        try:
            publisher = LightPublisher(tr, topic)
            describe = getattr(sensor, "describe", None)
            print("minitaxis publish-light: %s -> sensor_msgs/Illuminance on %s at %g Hz; %s"
                  % (describe() if callable(describe) else args.sensor, topic, args.rate,
                     tr.describe()), file=err, flush=True)
            period = 1.0 / args.rate
            start = time.monotonic()
            last_report = -ERROR_REPORT_EVERY_S
            k = 0
            while not stop.is_set():
                now = time.monotonic()
                if args.duration is not None and now - start >= args.duration:
                    break
                try:
                    publisher.publish(sensor.read())
                    published += 1
                except (SensorError, BadReading) as e:
                    failed += 1
                    if now - last_report >= ERROR_REPORT_EVERY_S:
                        last_report = now
                        print("minitaxis publish-light: reading not published: %s" % e,
                              file=err, flush=True)
                k += 1
                delay = start + k * period - time.monotonic()
                if delay < 0:  # the sensor is slower than --rate: go as fast as it is
                    k = int((time.monotonic() - start) / period) + 1
                    delay = 0.0
                if args.duration is not None:  # a slow --rate still ends on time
                    delay = min(delay, max(start + args.duration - time.monotonic(), 0.0))
                stop.wait(delay)
        finally:
            tr.close()
    finally:
        signals.restore()
        sensor.close()
    print(dumps({"topic": topic, "published": published, "failed_reads": failed}))
    return signals.status
