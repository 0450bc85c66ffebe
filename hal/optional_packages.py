"""An optional package that is not installed: one kind of error, one message form, one exit
status.

The adapters need packages the core does not: ``smbus2`` and ``pyserial``
(extra ``hal``), ``cyclonedds`` (extra ``dds``), ``rclpy`` (a sourced ROS 2
installation; on x86_64 Linux with CPython 3.10-3.12 also the ROS 2 Jazzy
wheels of extra ``ros2``) and ROS 2 message packages such as
``irobot_create_msgs`` (apt only). When one is missing they raise
:class:`SensorPackageMissing` or :class:`DrivePackageMissing` (still a
``SensorError`` / ``DriveError``), whose message names the package and how to
get it, and the commands ``run``, ``probe``, ``twin`` and ``publish-light``
exit with :data:`EXIT_STATUS`: a setup problem, like a usage error, not a
fault of the hardware.
"""

from typing import Optional

from minitaxis.errors import DriveError, MinitaxisError, SensorError, install_hint

EXIT_STATUS = 2
"""Exit status of a command that cannot run because an optional package is missing."""


def needs(what: str, package: str, extra: str) -> str:
    """``"<what> needs the <package> package, which is not installed: pip install ..."``."""
    return "%s needs the %s package, which is not installed: %s" % (
        what, package, install_hint(extra))


class PackageMissing(MinitaxisError):
    """An optional package is missing; ``package`` is its import name, ``extra`` the pip
    extra that installs it (None when pip cannot, as for rclpy)."""

    def __init__(self, message: str, package: str, extra: Optional[str] = None) -> None:
        super().__init__(message)
        self.package = package
        self.extra = extra


class SensorPackageMissing(PackageMissing, SensorError):
    """A sensor adapter's package is missing."""


class DrivePackageMissing(PackageMissing, DriveError):
    """A drive or middleware package is missing."""
