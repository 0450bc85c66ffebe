"""Small helpers every kind of test uses (fixtures are in ``conftest.py``).

- :func:`bits`: a float's IEEE-754 bits, for bit-for-bit comparisons;
- :class:`Replay`: a random source that returns given uniforms (the exactness tests);
- :func:`wait_until`: poll a condition with a timeout (no fixed sleeps in tests);
- :func:`random_readings`: a seeded list of readings for an emulated sensor;
- :func:`load_tool`: a script of ``tools/`` imported as a module;
- :func:`dask_cluster`: a real ``dask scheduler`` (and workers) in other processes.
"""

import contextlib
import importlib.util
import json
import random
import struct
import subprocess
import sys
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


@contextlib.contextmanager
def dask_cluster(directory, workers=1, extra=()):
    """A real ``dask scheduler`` on loopback and ``workers`` ``dask worker`` processes (each
    given ``extra`` options too, e.g. TLS files), yielding the scheduler's address; all are
    stopped on exit. Their output goes to ``directory/dask.log``."""
    info = directory / "scheduler.json"
    log = open(directory / "dask.log", "w")
    procs = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler",
                               "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(info)] + list(extra),
                              stdout=log, stderr=log)]
    try:
        t0 = time.monotonic()
        while not info.exists() or not info.read_text().strip():
            assert time.monotonic() - t0 < 60, "the scheduler did not start"
            time.sleep(0.1)
        address = json.loads(info.read_text())["address"]
        for _ in range(workers):
            procs.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker",
                                           address, "--nworkers", "1", "--nthreads", "1",
                                           "--no-dashboard"] + list(extra),
                                          stdout=log, stderr=log))
        yield address
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
        log.close()
