"""Small helpers every kind of test uses (fixtures are in ``conftest.py``).

- :func:`bits`: a float's IEEE-754 bits, for bit-for-bit comparisons;
- :class:`Replay`: a random source that returns given uniforms (the exactness tests);
- :func:`wait_until`: poll a condition with a timeout (no fixed sleeps in tests);
- :func:`random_readings`: a seeded list of readings for an emulated sensor;
- :func:`load_tool`: a script of ``tools/`` imported as a module.
"""

import importlib.util
import random
import struct
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def bits(x):
    """The 8 bytes of ``x`` as an IEEE-754 double (little-endian): equal bits, equal bytes."""
    return struct.pack("<d", float(x))


class Replay:
    """A zero-argument random source that returns given uniforms, in order."""

    def __init__(self):
        self.values = []

    def __call__(self):
        return self.values.pop(0)


def wait_until(predicate, timeout=10.0, step=0.01):
    """Poll ``predicate`` until it holds (True) or ``timeout`` seconds pass (False)."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            return False
        time.sleep(step)
    return True


def random_readings(seed, low, high, count, digits):
    """``count`` readings uniform in ``[low, high]``, rounded to ``digits``, from ``seed``."""
    rng = random.Random(seed)
    return [round(rng.uniform(low, high), digits) for _ in range(count)]


def load_tool(name):
    """``tools/NAME.py`` imported as the module ``tool_NAME`` (the tools are scripts, not a
    package)."""
    spec = importlib.util.spec_from_file_location("tool_" + name, ROOT / "tools" / (name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
