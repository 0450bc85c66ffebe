"""Physical constants of the iRobot Create 3 (its documented limits; the thesis, chapter 3).

The one place these numbers live; the motion primitives, the simulator and
the ROS 2 adapter all read them from here.
"""

MAX_LINEAR_M_S = 0.306  # firmware cap with the default safety setting
MAX_ANGULAR_RAD_S = 1.9  # about 1.9 rad/s
WHEEL_BASE_M = 0.235  # L, distance between the wheel centres
WHEEL_RADIUS_M = 0.036  # r
BODY_RADIUS_M = 0.15  # near-circular body
WATCHDOG_S = 0.5  # wheels stop this long after the last cmd_vel
SENSOR_OFFSET_M = 0.14  # front-mounted light sensor, ahead of the centre (thesis 4.4)


def clip(value, limit):
    """``value`` clipped to ``[-limit, limit]``, as the robot clips commands."""
    if value > limit:
        return limit
    if value < -limit:
        return -limit
    return value
