"""The compiled kernel's switches and its compiler (see :mod:`sim.batch_kernel`)."""

import importlib.util
import os

__all__ = ["MODES", "AUTO_SLOTS", "AUTO_MAX_ROBOTS", "available", "suits", "mode", "enabled",
           "use_for", "loaded", "jit_loops"]

MODES = ("auto", "numba", "numpy")
AUTO_SLOTS = 1500  # slots a process asks for from which auto loads the loops (bench.py)
AUTO_MAX_ROBOTS = 1500  # auto runs larger batches on numpy: the loops' cost per robot is
# higher than numpy's whole-array calls' (numba / numpy per slot in tools/bench.py runs and
# direct measurements, extremum seeking: 0.3-0.55 at 100 robots, 0.73 at 500, 0.81-1.06 at
# 1,000, 0.93-1.15 at 2,000; the learner 1.24-2.46 at 10,000): the crossover is 1,000-2,000
_LOADED = set()  # namespaces (module names) whose loops are compiled in this process
_ASKED = [0]  # decision slots the engine was asked for in this process (auto)


def available():
    """Whether numba is installed (without importing it)."""
    return importlib.util.find_spec("numba") is not None


def mode():
    """``MINITAXIS_KERNEL`` as one of :data:`MODES` (anything else: ``auto``)."""
    value = os.environ.get("MINITAXIS_KERNEL", "auto")
    return value if value in MODES else "auto"


def enabled():
    """Whether the loops are forced on: ``MINITAXIS_KERNEL=numba`` and numba installed."""
    return mode() == "numba" and available()


def loaded():
    """Whether the loops are loaded in this process already (then they cost nothing more)."""
    return bool(_LOADED)


def suits(robots):
    """Whether a batch of ``robots`` robots runs on the loops once they are chosen: always
    with ``numba``; ``auto``: at most :data:`AUTO_MAX_ROBOTS`."""
    return mode() == "numba" or robots <= AUTO_MAX_ROBOTS


def use_for(slots, robots=1):
    """Whether an engine call of ``slots`` decision slots of batches of at most ``robots``
    robots runs on the loops: always with ``numba``, never with ``numpy`` or without numba;
    ``auto``: for at most :data:`AUTO_MAX_ROBOTS` robots, once the loops are loaded or once
    this process has asked for :data:`AUTO_SLOTS` such slots (this call's included)."""
    m = mode()
    if m == "numpy" or not available():
        return False
    if not suits(robots):
        return False
    if m == "numba":
        return True
    if loaded():
        return True
    _ASKED[0] += slots
    return _ASKED[0] >= AUTO_SLOTS


def jit_loops(namespace, names):
    """Compile the functions ``names`` of a module's ``namespace`` (its ``globals()``) with
    numba, in that order, rebinding them there, so that a loop calling another calls the
    compiled one (list callees first). Once per module; numba's cache keeps them."""
    key = namespace["__name__"]
    if key in _LOADED:
        return
    import numba

    jit = numba.njit(cache=True, nogil=True, error_model="numpy")  # IEEE: x / 0 is inf
    for name in names:
        namespace[name] = jit(namespace[name])
    _LOADED.add(key)

