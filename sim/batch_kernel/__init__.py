"""An optional compiled kernel (numba) for the batch engine's decision slot, bit for bit.

With numba installed (``pip install -e '.[accel]'`` in the clone), the batch engine can
run a decision slot as a few compiled loops over the robots instead of some
hundreds of numpy calls:

================================ ===================================================
loop                             what it replaces
================================ ===================================================
:mod:`.world`                    the world's arcs and the walls' near test, the
                                 distances to the peak and the metrics' pass over
                                 every piece (:mod:`sim.batch_world`,
                                 :mod:`sim.batch_metrics`)
:mod:`.read`                     the fields' arithmetic around their ``exp`` and
                                 the sensor model (:class:`sim.batch_world.BatchSensor`)
each batch form's ``_loop``      the controller's decision and its command
                                 (:mod:`sim.batch_controllers`)
================================ ===================================================

Each loop does the same IEEE operations in the same order as the numpy code it
replaces, so a run gives the same result, bit for bit, with or without it
(``tests/test_batch_kernel.py``). What stays numpy: every transcendental whose
numpy result may differ from libm's in the last bit (numpy's SIMD ``exp``, the
walls' ``arcsin``/``arccos``), called once per slot on whole arrays; the exact
solutions of the metrics' queued pieces, walls met, bumps, the watchdog, traces,
recordings and action bins (a batch with any of the last four runs its slots on
numpy), and any field or sensor model without a loop (several lamps, a recorded
spread).

``MINITAXIS_KERNEL`` chooses: ``numba`` (always, where installed), ``numpy``
(never), unset or ``auto`` (where installed, for batches of at most
:data:`AUTO_MAX_ROBOTS` robots, once the process has asked the engine for
:data:`AUTO_SLOTS` decision slots of them in all, or the loops are loaded):
importing numba and loading the compiled loops from numba's cache costs about
0.8 s of CPU per process (the first run on a machine compiles them, once, into
``__pycache__``), which a few thousand slots win back; from about 1,000 robots a
batch, numpy's whole-array calls cost no more per slot than the loops
(``tools/bench.py --only compiled``). Since the results are the same, the choice
changes only the time.
"""

from sim.batch_kernel.jit import (AUTO_MAX_ROBOTS, AUTO_SLOTS, MODES, available, enabled,
                                  jit_loops, loaded, mode, suits, use_for)

__all__ = ["MODES", "AUTO_SLOTS", "AUTO_MAX_ROBOTS", "available", "suits", "mode", "enabled",
           "use_for", "loaded", "jit_loops", "compile_all"]


def compile_all():
    """Compile (or load from numba's cache) the world's and the sensor's loops (each batch
    form compiles its own: ``compile_loop``)."""
    from sim.batch_kernel import read, world

    world.compile_loops()
    read.compile_loops()
