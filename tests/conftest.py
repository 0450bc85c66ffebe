"""Fixtures shared by the tests.

- ``cli``: ``minitaxis ARGV`` in this process: ``cli("sim", "--seeds", 1)`` returns
  ``(exit status, stdout, stderr)``;
- ``device`` (per test) and ``module_device`` (per module): a real pseudo-terminal serial
  device (:class:`hal.emulated_serial.PtyDevice`). A module that wants it to stream
  readings says so in ``DEVICE_STREAM = {"readings": [...], "period_s": ..., "fmt": ...}``
  (repeated forever); without it the device stays silent until a test writes to it;
- ``loopback`` (per test) and ``module_loopback`` (per module): Cyclone DDS on the
  loopback interface only (``ros2_helpers.LOOPBACK_URI``), never the LAN;
- ``wait_until``: :func:`support.wait_until`, polling with a timeout;
- ``board``: a directory holding only the board's copy of the core
  (``micropython_support.BOARD_FILES``), as ``mpremote cp`` would put it on a board.

Temporary files (``tmp_path``, ``tempfile``, in this process and in the processes the
tests start) go to a tmpfs (``/dev/shm``) when ``$TMPDIR`` is unset and one exists: the
code under test fsyncs what it writes (SQLite studies, checkpoints, logs, bags), about
7 ms a call on this machine's disk and nothing on tmpfs. The tests kill writers and
read back what is left, which is about renames and what reached the file, both the
same on tmpfs; none can test survival of a power cut.
"""

import os
import shutil
import tempfile

import pytest

import support

FAST_TEMP = "/dev/shm"


def _temp_on_tmpfs():
    if "TMPDIR" not in os.environ and os.path.isdir(FAST_TEMP) and \
            os.access(FAST_TEMP, os.W_OK | os.X_OK):
        os.environ["TMPDIR"] = FAST_TEMP  # the children's tempfile and pytest's tmp_path
        tempfile.tempdir = None  # this process's tempfile.gettempdir() reads it again


_temp_on_tmpfs()

@pytest.fixture
def cli(capsys):
    """``run(*argv) -> (status, stdout, stderr)`` of ``minitaxis ARGV`` in this process."""
    from minitaxis.cli import main

    def run(*argv):
        status = main([str(a) for a in argv])
        out, err = capsys.readouterr()
        return status, out, err
    return run


def _pty_device(module):
    from hal.emulated_serial import PtyDevice

    device = PtyDevice()
    stream = getattr(module, "DEVICE_STREAM", None)
    if stream is not None:
        device.stream(list(stream["readings"]), period_s=stream["period_s"],
                      fmt=stream.get("fmt", "%r"), repeat=True)
    return device


@pytest.fixture
def device(request):
    """A serial light sensor on a real pty (streaming the module's ``DEVICE_STREAM``)."""
    with _pty_device(request.module) as d:
        yield d


@pytest.fixture(scope="module")
def module_device(request):
    """:func:`device`, shared by every test of the module."""
    with _pty_device(request.module) as d:
        yield d


def _use_loopback(mp, *unset):
    from ros2_helpers import LOOPBACK_URI

    mp.setenv("CYCLONEDDS_URI", LOOPBACK_URI)
    for name in unset:
        mp.delenv(name, raising=False)


@pytest.fixture
def loopback(monkeypatch):
    """This process's Cyclone DDS on loopback only, with the default middleware for rclpy."""
    _use_loopback(monkeypatch, "RMW_IMPLEMENTATION")


@pytest.fixture(scope="module")
def module_loopback():
    """:func:`loopback` for a whole module (and no ``ROS_DOMAIN_ID`` of the caller's)."""
    with pytest.MonkeyPatch.context() as mp:
        _use_loopback(mp, "RMW_IMPLEMENTATION", "ROS_DOMAIN_ID")
        yield


@pytest.fixture
def wait_until():
    """:func:`support.wait_until`: poll a condition until it holds or a timeout passes."""
    return support.wait_until


@pytest.fixture(scope="module")
def board(tmp_path_factory):
    """A directory holding only the board's copy of the core, ``minitaxis/*.py``."""
    from micropython_support import BOARD_FILES, ROOT

    root = tmp_path_factory.mktemp("board")
    (root / "minitaxis").mkdir()
    for name in BOARD_FILES:
        shutil.copy(ROOT / "minitaxis" / (name + ".py"), root / "minitaxis")
    return root
