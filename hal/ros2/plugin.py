"""The ROS 2 plugin of ``minitaxis run`` and ``minitaxis probe``.

The run and probe commands import this module when it is importable and call:

- ``add_arguments(parser)``: the ROS options ``--domain-id``, ``--transport``,
  ``--hazards``, ``--odom-timeout``, ``--max-reading-age``;
- ``open_drive(spec, args)`` for ``create3`` / ``create3:NAMESPACE``: a
  :class:`~hal.ros2.create3.Create3Drive` (drive, pose and hazard ports; ``close()``);
- ``open_sensor(spec, args)`` for ``ros:TOPIC``: a :class:`~hal.ros2.light.RosLight`;
- ``probe_drive(spec, args, out) -> int``: is odometry arriving, at what rate, and
  the battery; 0 if odometry arrives, else 1 (:mod:`hal.ros2.probe`).

A drive and a sensor opened in one process share one transport
(:func:`hal.ros2.session.shared_transport`); it closes with the last of them.
Which transport ``--transport auto`` chose and why, and a hazard topic that
cannot be read, are said once on stderr.
"""

from minitaxis.errors import DriveError, SensorError
from hal.optional_packages import PackageMissing, SensorPackageMissing
from hal.ros2 import contract, create3, light, probe, session
from hal.ros2.session import drive_namespace, sensor_topic

__all__ = ["add_arguments", "open_drive", "open_sensor", "probe_drive"]


def add_arguments(parser, sensor: bool = True, drive: bool = True, hazards: bool | None = None):
    """Add the ROS 2 options to ``parser`` (an argparse parser or group).

    ``hazards`` (default: ``drive``) adds ``--hazards``.
    """
    what = [w for w, used in (("drive create3[:NAMESPACE]", drive), ("sensor ros:TOPIC", sensor))
            if used]
    group = parser.add_argument_group("ROS 2 (%s)" % ", ".join(what) if what else "ROS 2")
    group.add_argument("--domain-id", type=int, default=None, metavar="N",
                       help="ROS 2 domain id (default: $ROS_DOMAIN_ID, else 0); must equal "
                            "the robot's")
    group.add_argument("--transport", choices=contract.TRANSPORTS, default=contract.AUTO,
                       help="rclpy (ROS 2's client: a sourced ROS 2, or the ros-jazzy wheels) "
                            "or dds (cyclonedds package, no ROS); auto (default): rclpy when "
                            "it can carry every message the command uses (hazards need "
                            "irobot_create_msgs), else dds; the choice is printed")
    if drive if hazards is None else hazards:
        group.add_argument("--hazards", choices=contract.HAZARD_POLICIES,
                           default=contract.HAZARDS_AUTO,
                           help="auto (default): without irobot_create_msgs go on without the "
                                "hazard topic and say so once; required: refuse instead")
    if drive:
        group.add_argument("--odom-timeout", type=float, default=create3.ODOM_TIMEOUT_S,
                           metavar="S", help="fail if no odometry arrives for S seconds "
                                             "(default %(default)s)")
    if sensor:
        group.add_argument("--max-reading-age", type=float, default=light.MAX_AGE_S,
                           metavar="S", help="a ros: light reading older than S seconds is "
                                             "an error (default %(default)s)")
    return group


def open_drive(spec: str, args) -> create3.Create3Drive:
    """The Create 3 named by ``spec``, connected and with odometry arriving.

    A malformed spec or option is a ``UsageError``; no odometry is a ``DriveError``.
    """
    ns = session.usage(drive_namespace, spec)
    shared = session.usage(session.transport_for, args)
    try:
        drive = create3.Create3Drive(shared, ns,
                                     odom_timeout_s=session.option(args, "odom_timeout",
                                                                   create3.ODOM_TIMEOUT_S),
                                     owns_transport=True, hazards=session.hazards(args))
    except BaseException:
        shared.close()
        raise
    session.note(drive.hazards_missing)
    return drive


def open_sensor(spec: str, args) -> light.RosLight:
    """A light sensor reading ``sensor_msgs/Illuminance`` from the topic in ``spec``."""
    topic = session.usage(sensor_topic, spec)
    try:
        shared = session.usage(session.transport_for, args)
    except PackageMissing as e:  # same cause, reported as the sensor's
        raise SensorPackageMissing(str(e), e.package, e.extra) from e
    except DriveError as e:
        raise SensorError(str(e)) from e
    try:
        return light.RosLight(shared, topic,
                              max_age_s=session.option(args, "max_reading_age", light.MAX_AGE_S),
                              first_timeout_s=session.option(args, "odom_timeout",
                                                             light.FIRST_TIMEOUT_S),
                              owns_transport=True)
    except BaseException:
        shared.close()
        raise


def probe_drive(spec: str, args, out) -> int:
    """Report on ``out`` whether the robot's odometry arrives; 0 if it does, else 1."""
    return probe.probe(spec, args, out)
