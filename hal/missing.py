"""Old name of :mod:`hal.optional_packages` (an optional package that is not installed),
kept as an alias.

Importing this module gives that very module (one set of names, one source of
truth); new code imports :mod:`hal.optional_packages`.
"""

import importlib
import sys

sys.modules[__name__] = importlib.import_module("hal.optional_packages")
