"""An emulated serial device on a pseudo-terminal: the other end of a ``SerialSensor``.

:class:`PtyDevice` opens a pseudo-terminal pair (``os.openpty``); programs
open :attr:`PtyDevice.port` (``/dev/pts/N``) with pyserial exactly as they
would open ``/dev/ttyACM0``, and the device writes into the other end, like a
microcontroller printing readings. It records what it sent and lets a test
play normal lines, bursts, garbage, silence and a disconnect, from the test's
thread or from a player thread (:meth:`play`, :meth:`stream`).

Like a real UART, it never blocks: when nobody reads the port and the
terminal's buffer is full, further bytes are dropped (and counted).

Run as a script, it prints the port name and streams readings (a slow sine,
or the lines of a file) for trying ``minitaxis probe``/``run`` without
hardware::

    python -m hal.emulated_serial --rate 20

"""

import errno
import fcntl
import math
import os
import struct
import termios
import threading
import time
import tty
from typing import Iterable, Optional, Sequence


class PtyDevice:
    """A device writing into a pseudo-terminal; open :attr:`port` to read it."""

    def __init__(self):
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)  # no echo or line editing, like a USB CDC serial device
        flags = fcntl.fcntl(self._master, fcntl.F_GETFL)
        fcntl.fcntl(self._master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
        self.port = os.ttyname(self._slave)
        self.sent = []  # every chunk of bytes written, in order
        self.dropped = 0  # bytes dropped because the port's buffer was full
        self.connected = True
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread = None

    # ----- writing ------------------------------------------------------------------

    def write(self, data: bytes) -> None:
        """Write raw bytes (dropped, and counted, if the port's buffer is full)."""
        with self._lock:
            if not self.connected:
                return
            self.sent.append(bytes(data))
            view = memoryview(bytes(data))
            while view:
                try:
                    n = os.write(self._master, view)
                except BlockingIOError:
                    self.dropped += len(view)
                    return
                except OSError as e:
                    if e.errno in (errno.EIO, errno.EBADF):
                        return
                    raise
                view = view[n:]

    def line(self, text: str) -> None:
        """Write one line (``text`` plus ``\\n``)."""
        self.write(text.encode("utf-8") + b"\n")

    def burst(self, texts: Iterable[str]) -> None:
        """Write many lines in one write, as a device that was buffering would."""
        self.write(b"".join(t.encode("utf-8") + b"\n" for t in texts))

    def pending(self) -> int:
        """Bytes written but not yet read by the program on the port (TIOCINQ)."""
        buf = fcntl.ioctl(self._slave, termios.TIOCINQ, b"\0\0\0\0")
        return struct.unpack("i", buf)[0]

    def wait_delivered(self, nbytes: int, timeout: float = 5.0) -> bool:
        """Wait until at least ``nbytes`` are in the port's input queue; False on time-out.

        A pseudo-terminal hands bytes over asynchronously; tests that need a
        whole burst to be readable at once wait for it with this.
        """
        deadline = time.monotonic() + timeout
        while self.pending() < nbytes:
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.001)
        return True

    def disconnect(self) -> None:
        """Unplug: close the terminal; readers then get an I/O error."""
        with self._lock:
            if self.connected:
                self.connected = False
                os.close(self._master)
                os.close(self._slave)

    # ----- players ----------------------------------------------------------------------

    def play(self, steps: Sequence[tuple]) -> threading.Thread:
        """Play ``steps`` in a thread; each step is one of ``("line", text)``,
        ``("burst", [texts])``, ``("bytes", raw)``, ``("sleep", seconds)``,
        ``("disconnect",)``. Returns the thread (see :meth:`wait`)."""
        def run():
            for step in steps:
                if self._stop.is_set():
                    return
                kind = step[0]
                if kind == "line":
                    self.line(step[1])
                elif kind == "burst":
                    self.burst(step[1])
                elif kind == "bytes":
                    self.write(step[1])
                elif kind == "sleep":
                    self._stop.wait(step[1])
                elif kind == "disconnect":
                    self.disconnect()
                else:
                    raise ValueError("unknown step %r" % (step,))
        return self._start(run)

    def stream(self, values: Iterable, period_s: float, fmt: str = "%r",
               repeat: bool = False) -> threading.Thread:
        """Write each of ``values`` as a line every ``period_s`` seconds in a thread."""
        values = list(values)

        def run():
            while not self._stop.is_set():
                for v in values:
                    if self._stop.is_set() or not self.connected:
                        return
                    self.line(fmt % (v,))
                    self._stop.wait(period_s)
                if not repeat:
                    return
        return self._start(run)

    def _start(self, target):
        self.stop()
        self._stop.clear()
        self._thread = threading.Thread(target=target, daemon=True, name="PtyDevice " + self.port)
        self._thread.start()
        return self._thread

    def wait(self, timeout: Optional[float] = None) -> None:
        """Wait for the player thread to finish its steps."""
        if self._thread is not None:
            self._thread.join(timeout)

    def stop(self) -> None:
        """Stop the player thread (the terminal stays open)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join()
        self._thread = None

    def close(self) -> None:
        """Stop playing and close the terminal."""
        self.stop()
        self.disconnect()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def main(argv=None):
    """Print the port, then stream readings until Ctrl-C."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m hal.emulated_serial",
                                     description="An emulated serial sensor on a pseudo-terminal.")
    parser.add_argument("--rate", type=float, default=10.0, help="lines per second (default 10)")
    parser.add_argument("file", nargs="?", help="play the lines of this file (repeating) instead "
                                                "of a slow sine")
    args = parser.parse_args(argv)
    if not args.rate > 0:
        parser.error("--rate %r is invalid: expected lines per second > 0" % args.rate)
    with PtyDevice() as device:
        print(device.port, flush=True)
        if args.file:
            with open(args.file) as f:
                values = [line.rstrip("\n") for line in f if line.strip()]
            device.stream(values, 1.0 / args.rate, fmt="%s", repeat=True)
        else:
            values = [100.0 + 50.0 * math.sin(2 * math.pi * i / 200.0) for i in range(200)]
            device.stream(values, 1.0 / args.rate, fmt="%.3f", repeat=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            return 0


if __name__ == "__main__":
    raise SystemExit(main())
