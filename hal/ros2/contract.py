"""The transport contract: what the drive, the light sensor and the twin may ask of a transport.

A transport publishes and subscribes the neutral values of
:mod:`hal.ros2.messages` on fully qualified ROS 2 topic names:

- ``publisher(topic, kind, qos)`` -> an object with ``publish(value)``;
- ``subscribe(topic, kind, qos, callback)``: ``callback(value)`` runs on the
  transport's own thread for every message that arrives;
- ``unavailable(kind)``: None when the transport can carry ``kind``, else one
  line saying why not and what to install (the rclpy transport cannot carry
  hazards without the ``irobot_create_msgs`` package);
- ``close()`` (also ``with``), after which no callback runs.

QoS profiles (as the Create 3 documentation asks):

=============== ========================================== ======================
profile         policies                                   used for
=============== ========================================== ======================
``RELIABLE``    reliable, keep last 10, volatile           ``cmd_vel``
``SENSOR``      best effort, keep last 5, volatile         odom, hazards, battery,
                (rclpy's ``qos_profile_sensor_data``)      light
``TEAM``        reliable, keep last 1, transient local     team messages
                                                           (``run --share``): a
                                                           robot that joins late
                                                           gets each peer's last
=============== ========================================== ======================

The implementations are :mod:`hal.ros2.dds` (Cyclone DDS, no ROS needed),
:mod:`hal.ros2.rclpy_transport` (ROS 2's own client) and
:mod:`hal.ros2.memory` (in one process, no middleware: for testing adapter
logic); :mod:`hal.ros2.transport` picks and opens one. This module imports
none of them.
"""

import os

RELIABLE = "reliable"
SENSOR = "sensor"
TEAM = "team"
QOS_PROFILES = (RELIABLE, SENSOR, TEAM)
RELIABLE_DEPTH = 10  # cmd_vel: keep last 10 (create3_docs; rclcpp's default depth)
SENSOR_DEPTH = 5  # rmw_qos_profile_sensor_data
TEAM_DEPTH = 1  # a team message replaces the one before

AUTO = "auto"
DDS = "dds"
RCLPY = "rclpy"
MEMORY = "memory"
TRANSPORTS = (AUTO, DDS, RCLPY)
"""The choices of ``--transport`` (``memory`` is for tests, not a command-line choice)."""

HAZARDS_AUTO = "auto"
HAZARDS_REQUIRED = "required"
HAZARD_POLICIES = (HAZARDS_AUTO, HAZARDS_REQUIRED)
"""``--hazards``: ``auto`` goes on without the hazard topic when the transport cannot carry
it (saying so once); ``required`` refuses instead."""


class Transport:
    """Base of the transports: see the module docstring for the contract."""

    name = None
    chosen_because = None  # set by the factory when --transport auto chose this transport

    def __init__(self, domain_id: int):
        self.domain_id = domain_id

    def publisher(self, topic: str, kind: str, qos: str):
        raise NotImplementedError

    def subscribe(self, topic: str, kind: str, qos: str, callback) -> object:
        raise NotImplementedError

    def unavailable(self, kind: str) -> str | None:
        """None if ``kind`` can be carried; else why not (one line naming the package)."""
        return None

    def close(self) -> None:
        raise NotImplementedError

    def describe(self) -> str:
        """One line for logs: transport, domain and middleware."""
        return "%s transport, ROS domain %d" % (self.name, self.domain_id)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def rmw_hint(transport_name: str) -> str:
    """What to check about the middleware, for error messages."""
    if transport_name == DDS:
        return ("the robot's middleware: in the Create 3 web app, Application > "
                "Configuration, RMW_IMPLEMENTATION should be rmw_cyclonedds_cpp, the DDS "
                "this transport speaks (then Restart Application)")
    rmw = os.environ.get("RMW_IMPLEMENTATION", "") or "the ROS 2 default"
    return ("the middleware: RMW_IMPLEMENTATION here is %s and must match the robot's "
            "(Create 3 web app, Application > Configuration)" % rmw)
