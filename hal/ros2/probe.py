"""``minitaxis probe --drive create3[:NS]``: is the robot there, and how is it doing.

Exit status: 0 odometry arrived; 1 it did not (or the middleware failed);
:data:`hal.optional_packages.EXIT_STATUS` (2) the transport's package is
missing (cyclonedds, or rclpy without a sourced ROS 2), or ``--hazards
required`` and the transport cannot carry hazards. Every failure is one line.
"""

import math
import time

from minitaxis.errors import DriveError
from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
from hal.ros2 import create3, session, transport as factory

PROBE_WINDOW_S = 2.0  # how long the probe listens after the first odometry


def _report(drive, out):
    rate = drive.odom_rate()
    odom, age = drive.odometry()
    print("odometry: yes, %s on %s (newest %.2f s old)"
          % ("%.1f Hz" % rate if rate else "rate unknown", drive.topics["odom"], age), file=out)
    print("pose: x=%.3f m, y=%.3f m, heading=%.1f deg"
          % (odom.x, odom.y, math.degrees(odom.heading)), file=out)
    if drive.hazards_missing:
        print(drive.hazards_missing, file=out)
    else:
        print("hazard: %s" % (drive.hazard() or "none"), file=out)
    battery = drive.battery()
    if battery is None:
        print("battery: not published on %s" % drive.topics["battery_state"], file=out)
    else:
        print("battery: %.0f %% (%.2f V)" % (100.0 * battery.percentage, battery.voltage),
              file=out)


def probe(spec: str, args, out) -> int:
    """Listen to the robot without moving it; print a report on ``out``; 0 if odometry came."""
    ns = session.usage(session.drive_namespace, spec)
    print("drive: create3, namespace %s" % (ns or "(none)"), file=out)
    try:
        shared = session.usage(session.transport_for, args, False)
    except DriveError as e:
        print("transport: unavailable: %s" % e, file=out)
        return EXIT_MISSING if isinstance(e, PackageMissing) else 1
    timeout = session.option(args, "odom_timeout", create3.ODOM_TIMEOUT_S)
    drive = None
    try:
        chosen = factory.choice_line(shared)
        print("transport: %s%s" % (shared.describe(), " (%s)" % chosen if chosen else ""),
              file=out)
        try:
            drive = create3.Create3Drive(shared, ns, odom_timeout_s=timeout, wait=False,
                                         hazards=session.hazards(args))
            drive.wait_for_odom(timeout)
        except DriveError as e:
            if isinstance(e, PackageMissing):
                print("error: %s" % e, file=out)
                return EXIT_MISSING
            print("odometry: none on %s" % (drive.topics["odom"] if drive else ns + "/odom"),
                  file=out)
            print("error: %s" % e, file=out)
            return 1
        time.sleep(PROBE_WINDOW_S)
        _report(drive, out)
        return 0
    finally:
        if drive is not None:
            drive.close()  # publishes zero velocity: the probe never leaves it moving
        shared.close()
