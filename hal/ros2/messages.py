"""Transport-neutral message values and the conversions both transports share.

Each transport (``dds``, ``rclpy``) turns its own message objects into these
named tuples and back, so the drive, the light sensor and the twin never see
a middleware type. Stamps are float seconds since the epoch (``header.stamp``);
headings are radians, counter-clockwise from the odometry frame's x axis.

====================== ======================================= ===================
kind                   value                                   ROS 2 type
====================== ======================================= ===================
``TWIST``              ``Velocity(linear, angular)``           geometry_msgs/Twist
``ODOMETRY``           ``Odom(stamp, x, y, heading, linear,    nav_msgs/Odometry
                       angular)``
``ILLUMINANCE``        ``Light(stamp, lux, variance)``         sensor_msgs/Illuminance
``HAZARDS``            ``Hazards(stamp, types)``               irobot_create_msgs/
                                                               HazardDetectionVector
``BATTERY``            ``Battery(stamp, percentage, voltage)`` sensor_msgs/BatteryState
``DIAGNOSTICS``        ``Diagnostics(stamp, statuses)``, each  diagnostic_msgs/
                       a ``Status(level, name, message,        DiagnosticArray
                       hardware_id, values)``
====================== ======================================= ===================

``KINDS`` are the robot's messages (what ``--transport auto`` chooses by);
``DIAGNOSTICS`` is what ``minitaxis run`` publishes about itself, beside them
(``ALL_KINDS``).
"""

import math
import time
from collections import namedtuple

from minitaxis import limits

TWIST = "twist"
ODOMETRY = "odometry"
ILLUMINANCE = "illuminance"
HAZARDS = "hazards"
BATTERY = "battery"
DIAGNOSTICS = "diagnostics"
KINDS = (TWIST, ODOMETRY, ILLUMINANCE, HAZARDS, BATTERY)
ALL_KINDS = KINDS + (DIAGNOSTICS,)

ROS_TYPES = {
    TWIST: ("geometry_msgs", "Twist"),
    ODOMETRY: ("nav_msgs", "Odometry"),
    ILLUMINANCE: ("sensor_msgs", "Illuminance"),
    HAZARDS: ("irobot_create_msgs", "HazardDetectionVector"),
    BATTERY: ("sensor_msgs", "BatteryState"),
    DIAGNOSTICS: ("diagnostic_msgs", "DiagnosticArray"),
}
"""kind -> (ROS 2 package, message name): the type is ``<package>/msg/<name>``."""
PACKAGE_HINTS = {"irobot_create_msgs": "sudo apt install ros-humble-irobot-create-msgs"}
"""How to install a ROS 2 message package that a ROS 2 installation may lack."""

Velocity = namedtuple("Velocity", "linear angular")
Velocity.__doc__ = "A velocity command: linear.x (m/s) and angular.z (rad/s) of a Twist."
Odom = namedtuple("Odom", "stamp x y heading linear angular")
Odom.__doc__ = "Odometry: planar pose (m, m, rad) and body velocity (m/s, rad/s)."
Light = namedtuple("Light", "stamp lux variance")
Light.__doc__ = "One light reading (lux; variance 0 means unknown)."
Hazards = namedtuple("Hazards", "stamp types")
Hazards.__doc__ = "The hazards detected now: a tuple of HazardDetection type codes."
Battery = namedtuple("Battery", "stamp percentage voltage")
Battery.__doc__ = "Battery state: charge as a fraction 0..1 and voltage (V)."
Status = namedtuple("Status", "level name message hardware_id values")
Status.__doc__ = ("One diagnostic_msgs/DiagnosticStatus: a level (OK, WARN, ERROR, STALE), "
                  "names, and values as a tuple of (key, value) strings.")
Diagnostics = namedtuple("Diagnostics", "stamp statuses")
Diagnostics.__doc__ = "A diagnostic_msgs/DiagnosticArray: a tuple of Status."

# diagnostic_msgs/msg/DiagnosticStatus levels (a ``byte`` on the wire).
OK = 0
WARN = 1
ERROR = 2
STALE = 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}
DIAGNOSTICS_TOPIC = "/diagnostics"  # absolute, as diagnostic_updater publishes and aggregators read

# irobot_create_msgs/msg/HazardDetection type codes (HazardDetection.msg).
BACKUP_LIMIT = 0
BUMP = 1
CLIFF = 2
STALL = 3
WHEEL_DROP = 4
OBJECT_PROXIMITY = 5
HAZARD_NAMES = {BACKUP_LIMIT: "backup_limit", BUMP: "bump", CLIFF: "cliff", STALL: "stall",
                WHEEL_DROP: "wheel_drop", OBJECT_PROXIMITY: "object_proximity"}
PAUSING_HAZARDS = (BUMP, CLIFF, WHEEL_DROP)
"""Hazards that pause the run (the robot's reflexes deal with them meanwhile)."""

# Frames the Create 3 uses in its odometry (create3_docs, "ROS 2 Coordinate System").
ODOM_FRAME = "odom"
BASE_FRAME = "base_link"


def now_stamp() -> float:
    """The current time as a stamp (ROS 2 stamps messages with the system clock)."""
    return time.time()


def split_stamp(stamp: float) -> tuple[int, int]:
    """Float seconds -> ``(sec, nanosec)`` of a builtin_interfaces/Time."""
    sec = math.floor(stamp)
    nanosec = int(round((stamp - sec) * 1e9))
    if nanosec >= 1000000000:
        sec, nanosec = sec + 1, nanosec - 1000000000
    return int(sec), nanosec


def join_stamp(sec: int, nanosec: int) -> float:
    """``(sec, nanosec)`` -> float seconds."""
    return sec + nanosec * 1e-9


def yaw_to_quaternion(heading: float) -> tuple[float, float, float, float]:
    """A rotation of ``heading`` rad about z as ``(x, y, z, w)``."""
    return 0.0, 0.0, math.sin(heading / 2.0), math.cos(heading / 2.0)


def quaternion_to_yaw(x: float, y: float, z: float, w: float) -> float:
    """The rotation about z (rad, -pi..pi) of a unit quaternion."""
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pausing_hazard(types) -> str | None:
    """The name of the first hazard in ``types`` that pauses the run, or None."""
    for code in types:
        if code in PAUSING_HAZARDS:
            return HAZARD_NAMES[code]
    return None


# -- what a message may carry: checked where it arrives (the ports), so a bad value from any
# publisher on the domain is a fault of the drive or sensor, never a number in the log --------

MAX_SPEED = 1.0e3
"""The largest body velocity accepted, m/s or rad/s (the Create 3 does 0.306 m/s)."""


def _real(value):
    return not isinstance(value, bool) and isinstance(value, (int, float)) \
        and value - value == 0.0


def _bad(kind, field, value, expected):
    shown = repr(value)
    if len(shown) > 40:
        shown = shown[:40] + "..."
    return "%s %s=%s: expected %s" % (kind, field, shown, expected)


def _stamp_problem(kind, stamp):
    """A stamp is a finite number, or None (a value made in this process, not yet sent)."""
    if stamp is not None and not _real(stamp):
        return _bad(kind, "stamp", stamp, "a finite number")
    return None


def odom_problem(odom) -> str | None:
    """None if ``odom`` is a pose a run can log, else what is wrong with it (one line)."""
    problem = _stamp_problem("odometry", odom.stamp)
    if problem:
        return problem
    for field in ("x", "y", "heading", "linear", "angular"):
        value = getattr(odom, field)
        if not _real(value):
            return _bad("odometry", field, value, "a finite number")
    for field in ("x", "y"):
        if abs(getattr(odom, field)) > limits.MAX_POSITION_M:  # the one a log may hold
            return _bad("odometry", field, getattr(odom, field),
                        "|%s| <= %g m" % (field, limits.MAX_POSITION_M))
    for field in ("linear", "angular"):
        if abs(getattr(odom, field)) > MAX_SPEED:
            return _bad("odometry", field, getattr(odom, field), "|v| <= %g" % MAX_SPEED)
    return None


def battery_problem(battery) -> str | None:
    """None if ``battery`` is a battery state (percentage 0..1, or NaN: unmeasured, as
    sensor_msgs/BatteryState allows; voltage finite, >= 0), else what is wrong with it."""
    p, v = battery.percentage, battery.voltage
    if not (isinstance(p, float) and p != p) and not (_real(p) and 0.0 <= p <= 1.0):
        return _bad("battery", "percentage", p, "0..1 (or NaN: not measured)")
    if not (_real(v) and v >= 0.0):
        return _bad("battery", "voltage", v, "a finite number of volts >= 0")
    return _stamp_problem("battery", battery.stamp)


def hazards_problem(hazards) -> str | None:
    """None if ``hazards`` lists HazardDetection type codes (ints 0..255), else what is wrong."""
    problem = _stamp_problem("hazards", hazards.stamp)
    if problem:
        return problem
    for code in hazards.types:
        if isinstance(code, bool) or not isinstance(code, int) or not 0 <= code <= 255:
            return _bad("hazards", "type", code, "a HazardDetection type code 0..255")
    return None


def light_problem(light) -> str | None:
    """None if ``light`` carries a finite illuminance, else what is wrong with it."""
    if not isinstance(light.lux, float) or not _real(light.lux):
        return _bad("illuminance", "illuminance", light.lux, "a finite number")
    return None
