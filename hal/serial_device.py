"""Old name of :mod:`hal.emulated_serial` (an emulated serial device on a pty), kept as an alias.

Importing this module gives that very module; ``python -m hal.serial_device``
still streams readings. New code imports :mod:`hal.emulated_serial`.
"""

import importlib
import sys

if __name__ == "__main__":
    raise SystemExit(importlib.import_module("hal.emulated_serial").main())
sys.modules[__name__] = importlib.import_module("hal.emulated_serial")
