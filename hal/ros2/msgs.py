"""Old name of :mod:`hal.ros2.dds_types` (ROS 2 message types as Cyclone DDS structs),
kept as an alias.

Importing this module gives that very module (one set of names, one source of
truth); new code imports :mod:`hal.ros2.dds_types`.
"""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("hal.ros2.dds_types")
