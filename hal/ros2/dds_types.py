"""ROS 2 message types as Cyclone DDS IDL structs, for talking to ROS 2 without ROS.

A ROS 2 message ``pkg/msg/Name`` travels over DDS as the type
``pkg::msg::dds_::Name_`` (the rmw naming rule), final (not appendable),
keyless, encoded as XCDR1 (plain CDR, little endian); its fields come in the
order of the ``.msg`` file. Each class below mirrors one ``.msg`` file of ROS 2
Humble (``builtin_interfaces``, ``std_msgs``, ``geometry_msgs``, ``nav_msgs``,
``sensor_msgs``, ``diagnostic_msgs``) or of ``irobot_create_msgs`` (``HazardDetection``,
``HazardDetectionVector``). ``tests/test_ros2_msgs.py`` checks their bytes
against ``rosbags``, an independent CDR implementation.

Requires the ``cyclonedds`` package (``pip install -e '.[dds]'`` in the clone).
"""

from dataclasses import dataclass, field

from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, byte, float32, float64, int32, sequence, uint8, uint32

# -- builtin_interfaces, std_msgs -------------------------------------------------


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    """builtin_interfaces/msg/Time: seconds and nanoseconds since the epoch."""
    sec: int32 = 0
    nanosec: uint32 = 0


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    """std_msgs/msg/Header."""
    stamp: Time = field(default_factory=Time)
    frame_id: str = ""


# -- geometry_msgs ------------------------------------------------------------------


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    """geometry_msgs/msg/Vector3."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Twist(IdlStruct, typename="geometry_msgs::msg::dds_::Twist_"):
    """geometry_msgs/msg/Twist: what ``cmd_vel`` carries (linear.x m/s, angular.z rad/s)."""
    linear: Vector3 = field(default_factory=Vector3)
    angular: Vector3 = field(default_factory=Vector3)


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    """geometry_msgs/msg/Point."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    """geometry_msgs/msg/Quaternion (the identity by default, as in the .msg file)."""
    x: float64 = 0.0
    y: float64 = 0.0
    z: float64 = 0.0
    w: float64 = 1.0


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    """geometry_msgs/msg/Pose."""
    position: Point = field(default_factory=Point)
    orientation: Quaternion = field(default_factory=Quaternion)


def _zeros36():
    return [0.0] * 36


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    """geometry_msgs/msg/PoseWithCovariance (row-major 6x6 covariance)."""
    pose: Pose = field(default_factory=Pose)
    covariance: array[float64, 36] = field(default_factory=_zeros36)


@dataclass
class TwistWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::TwistWithCovariance_"):
    """geometry_msgs/msg/TwistWithCovariance (row-major 6x6 covariance)."""
    twist: Twist = field(default_factory=Twist)
    covariance: array[float64, 36] = field(default_factory=_zeros36)


# -- nav_msgs, sensor_msgs -------------------------------------------------------------


@dataclass
class Odometry(IdlStruct, typename="nav_msgs::msg::dds_::Odometry_"):
    """nav_msgs/msg/Odometry: what the Create 3 publishes on ``odom`` (about 20 Hz)."""
    header: Header = field(default_factory=Header)
    child_frame_id: str = ""
    pose: PoseWithCovariance = field(default_factory=PoseWithCovariance)
    twist: TwistWithCovariance = field(default_factory=TwistWithCovariance)


@dataclass
class Illuminance(IdlStruct, typename="sensor_msgs::msg::dds_::Illuminance_"):
    """sensor_msgs/msg/Illuminance: one light reading (lux; 0 variance = unknown)."""
    header: Header = field(default_factory=Header)
    illuminance: float64 = 0.0
    variance: float64 = 0.0


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    """sensor_msgs/msg/JointState: what a team message travels as (:mod:`minitaxis.sharing`,
    "on the wire": robot id in ``header.frame_id``, ``[seq, best]`` in ``position``, the
    Q-table in ``velocity``)."""
    header: Header = field(default_factory=Header)
    name: sequence[str] = field(default_factory=list)
    position: sequence[float64] = field(default_factory=list)
    velocity: sequence[float64] = field(default_factory=list)
    effort: sequence[float64] = field(default_factory=list)


@dataclass
class BatteryState(IdlStruct, typename="sensor_msgs::msg::dds_::BatteryState_"):
    """sensor_msgs/msg/BatteryState (Humble field order); ``percentage`` is 0..1."""
    header: Header = field(default_factory=Header)
    voltage: float32 = 0.0
    temperature: float32 = 0.0
    current: float32 = 0.0
    charge: float32 = 0.0
    capacity: float32 = 0.0
    design_capacity: float32 = 0.0
    percentage: float32 = 0.0
    power_supply_status: uint8 = 0
    power_supply_health: uint8 = 0
    power_supply_technology: uint8 = 0
    present: bool = False
    cell_voltage: sequence[float32] = field(default_factory=list)
    cell_temperature: sequence[float32] = field(default_factory=list)
    location: str = ""
    serial_number: str = ""


# -- irobot_create_msgs ------------------------------------------------------------------


@dataclass
class HazardDetection(IdlStruct, typename="irobot_create_msgs::msg::dds_::HazardDetection_"):
    """irobot_create_msgs/msg/HazardDetection: ``type`` is one of ``messages.HAZARD_*``."""
    header: Header = field(default_factory=Header)
    type: uint8 = 0


@dataclass
class HazardDetectionVector(IdlStruct,
                            typename="irobot_create_msgs::msg::dds_::HazardDetectionVector_"):
    """irobot_create_msgs/msg/HazardDetectionVector: every hazard detected right now."""
    header: Header = field(default_factory=Header)
    detections: sequence[HazardDetection] = field(default_factory=list)


# -- diagnostic_msgs ------------------------------------------------------------------------


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    """diagnostic_msgs/msg/KeyValue: one named value of a status, as text."""
    key: str = ""
    value: str = ""


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    """diagnostic_msgs/msg/DiagnosticStatus: ``level`` is OK 0, WARN 1, ERROR 2, STALE 3 (a
    ``byte``, an IDL octet)."""
    level: byte = 0
    name: str = ""
    message: str = ""
    hardware_id: str = ""
    values: sequence[KeyValue] = field(default_factory=list)


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    """diagnostic_msgs/msg/DiagnosticArray: what ``/diagnostics`` carries."""
    header: Header = field(default_factory=Header)
    status: sequence[DiagnosticStatus] = field(default_factory=list)
