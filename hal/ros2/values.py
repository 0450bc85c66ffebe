"""Old name of :mod:`hal.ros2.messages` (transport-neutral message values), kept as an alias.

Importing this module gives that very module (one set of names, one source of
truth); new code imports :mod:`hal.ros2.messages`.
"""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("hal.ros2.messages")
