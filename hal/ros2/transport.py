"""Pick and open a ROS 2 transport: ``rclpy``, plain Cyclone DDS (``dds``) or ``memory``.

The contract every transport keeps (and the QoS profiles) is in
:mod:`hal.ros2.contract`; this module is the factory.

``--transport auto`` picks ``rclpy`` only when it can serve every message the
command needs (rclpy importable, the ``RMW_IMPLEMENTATION`` it names
installed, and each message package importable: ``irobot_create_msgs`` for
hazards is often missing), else ``dds`` when the ``cyclonedds`` package is
installed, else ``rclpy`` without what it cannot carry. The opened transport's
``chosen_because`` says why, for the command to print.
"""

import importlib.util
import os

from hal.optional_packages import DrivePackageMissing, needs as _needs
from hal.ros2 import names
from hal.ros2.contract import AUTO, DDS, MEMORY, RCLPY, TRANSPORTS, Transport
from hal.ros2.messages import KINDS, PACKAGE_HINTS, ROS_TYPES
from minitaxis.errors import DriveError

__all__ = ["choice_line", "choose", "open_transport", "rclpy_available", "rclpy_cannot",
           "resolve", "rmw_missing"]
RMW_ENV = "RMW_IMPLEMENTATION"


def _importable(name):
    try:
        return importlib.util.find_spec(name) is not None
    except (ImportError, ValueError):
        return False


def rclpy_available() -> bool:
    """Whether ``rclpy`` can be imported (a ROS 2 installation, or the ros-jazzy wheels)."""
    return _importable("rclpy")


def rmw_missing(environ=None) -> str | None:
    """Why the middleware ``$RMW_IMPLEMENTATION`` names cannot be loaded, or None.

    rcl ends the whole process (exit 102) when the named RMW is not there, so
    this is checked before rclpy is loaded: an RMW is installed when it is a
    Python package (the ros-jazzy wheels) or ``lib<rmw>.so`` lies in a
    ``$AMENT_PREFIX_PATH`` prefix or on ``$LD_LIBRARY_PATH`` (ROS 2 from apt).
    """
    environ = os.environ if environ is None else environ
    rmw = environ.get(RMW_ENV, "").strip()
    if not rmw or _importable(rmw):
        return None
    dirs = [os.path.join(p, "lib") for p in environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
            if p] + [d for d in environ.get("LD_LIBRARY_PATH", "").split(os.pathsep) if d]
    if any(os.path.exists(os.path.join(d, "lib%s.so" % rmw)) for d in dirs):
        return None
    return ("%s=%s, but that middleware is not installed: sudo apt install ros-humble-%s "
            "(or unset %s for the default)" % (RMW_ENV, rmw, rmw.replace("_", "-"), RMW_ENV))


def rclpy_cannot(kinds=KINDS) -> str | None:
    """Why rclpy cannot carry every kind in ``kinds``, or None when it can."""
    if not rclpy_available():
        return "rclpy is not importable (no ROS 2 sourced)"
    missing_rmw = rmw_missing()
    if missing_rmw:
        return missing_rmw
    for kind in KINDS:
        package = ROS_TYPES[kind][0]
        if kind in kinds and not _importable(package):
            return ("rclpy cannot carry %s: the ROS 2 message package %r is missing (%s)"
                    % (kind, package, PACKAGE_HINTS.get(package,
                                                         "install the ROS 2 package " + package)))
    return None


def choose(kind: str, needs=KINDS, required=None) -> tuple[str, str | None]:
    """``(transport, why)`` for ``--transport kind``; ``why`` is None unless ``kind`` is auto.

    ``needs``: the message kinds the command uses; ``required``: those it cannot
    go without (default: all of ``needs``).
    """
    if kind not in TRANSPORTS and kind != MEMORY:
        raise DriveError("transport %r is unknown: expected one of %s"
                         % (kind, ", ".join(TRANSPORTS)))
    if kind != AUTO:
        return kind, None
    why_not = rclpy_cannot(needs)
    if why_not is None:
        return RCLPY, "rclpy can carry every message this command uses"
    if _importable("cyclonedds"):
        return DDS, why_not
    if rclpy_cannot(needs if required is None else required) is None:
        return RCLPY, why_not + "; cyclonedds is not installed either, so rclpy without it"
    return DDS, why_not


def resolve(kind: str, needs=KINDS, required=None) -> str:
    """``"auto"`` -> the transport :func:`choose` picks; others checked and returned."""
    return choose(kind, needs, required)[0]


def _open_rclpy(domain):
    if not rclpy_available():
        raise DrivePackageMissing(
            "transport 'rclpy' needs a ROS 2 installation (rclpy is not importable): "
            "source /opt/ros/humble/setup.bash first (on x86_64 Linux with CPython 3.10-3.12, "
            "pip install -e '.[ros2]' in the minitaxis repository brings ROS 2 Jazzy's rclpy), or use --transport dds",
            "rclpy")
    missing_rmw = rmw_missing()
    if missing_rmw:
        raise DrivePackageMissing("transport 'rclpy': " + missing_rmw, "rmw")
    from hal.ros2.rclpy_transport import RclpyTransport
    return RclpyTransport(domain)


def _open_dds(domain, rclpy_cannot_because=None):
    try:
        from hal.ros2.dds import DdsTransport
    except ImportError as e:
        if getattr(e, "name", None) and e.name.split(".")[0] == "cyclonedds":
            if rclpy_cannot_because and rclpy_available():  # auto, and rclpy falls short too
                raise DrivePackageMissing(
                    "no transport can serve this command: %s; and %s"
                    % (rclpy_cannot_because, _needs("transport 'dds'", "cyclonedds", "dds")),
                    "cyclonedds", "dds") from e
            raise DrivePackageMissing(
                _needs("transport 'dds'", "cyclonedds", "dds") + "; or source a ROS 2 "
                "installation and use rclpy (--transport rclpy)", "cyclonedds", "dds") from e
        raise
    return DdsTransport(domain)


def open_transport(kind: str = AUTO, domain_id: int | None = None, needs=KINDS,
                   required=None) -> Transport:
    """A started transport of ``kind`` (``auto``, ``dds``, ``rclpy``, ``memory``) on ``domain_id``.

    ``domain_id`` None means ``$ROS_DOMAIN_ID`` or 0, as in ROS 2. For ``auto``,
    ``needs``/``required`` are what the command uses (see :func:`choose`), and
    the transport's ``chosen_because`` says why it was picked.
    """
    chosen, why = choose(kind, needs, required)
    domain = names.domain_id(domain_id)
    if chosen == MEMORY:
        from hal.ros2.memory import MemoryTransport
        opened = MemoryTransport(domain)
    elif chosen == RCLPY:
        opened = _open_rclpy(domain)
    else:
        opened = _open_dds(domain, why)
    opened.chosen_because = why
    return opened


def choice_line(opened: Transport) -> str | None:
    """``"--transport auto chose dds: <why>"``, or None when the transport was named."""
    if opened.chosen_because is None:
        return None
    return "--transport auto chose %s: %s" % (opened.name, opened.chosen_because)
