"""SIGINT and SIGTERM for every long-running command: one mechanism, one exit status table.

:class:`StopOnSignal` records the first signal in :attr:`~StopOnSignal.received`
and sets :attr:`~StopOnSignal.event`; the exit status then says which signal
ended the command (130 Ctrl-C, 143 SIGTERM), as a shell would.

Two ways to stop:

* polling (``twin``, ``publish-light``): the loop waits on ``event`` and ends
  on its own terms;
* interrupting (``run``, made with ``interrupt=True``): the signal also raises
  ``KeyboardInterrupt`` (SIGINT) or :class:`Terminated` (SIGTERM) where the
  program is, so even a read blocked for minutes ends at once. Inside a
  :meth:`~StopOnSignal.held` block the exception waits until the outermost
  block ends (a decision's log row is never split from its snapshot); after
  :meth:`~StopOnSignal.hold_all` signals are only recorded (the way out runs
  to its end).
"""

import contextlib
import signal
import threading

EXIT_STATUS = {signal.SIGINT: 130, signal.SIGTERM: 143}
REASON = {signal.SIGINT: "interrupted (Ctrl-C)", signal.SIGTERM: "terminated (SIGTERM)"}


class Terminated(BaseException):
    """SIGTERM arrived (a BaseException, so no ``except Exception`` swallows it)."""


def exception_for(signum):
    """The exception a signal raises in ``interrupt`` mode."""
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


class StopOnSignal:
    """``install()`` routes SIGINT/SIGTERM here; ``restore()`` puts the old handlers back.

    Installing does nothing outside the main thread (Python only delivers signals there).
    """

    def __init__(self, interrupt=False):
        self.event = threading.Event()
        self.received = None
        self.interrupt = interrupt
        self._depth = 0
        self._pending = None
        self._old = {}

    def install(self):
        if threading.current_thread() is threading.main_thread():
            for sig in EXIT_STATUS:
                self._old[sig] = signal.signal(sig, self._handle)
        return self

    def restore(self):
        for sig, handler in self._old.items():
            signal.signal(sig, handler)
        self._old.clear()

    def _handle(self, signum, frame):
        if self.received is None:
            self.received = signum
        self.event.set()
        if not self.interrupt:
            return
        if self._depth:
            if self._pending is None:
                self._pending = signum
            return
        raise exception_for(signum)

    @contextlib.contextmanager
    def held(self):
        """A block no signal interrupts; a signal that arrived in it is raised at its end."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
        if not self._depth and self._pending is not None:
            signum, self._pending = self._pending, None
            raise exception_for(signum)

    def hold_all(self):
        """From now on signals are only recorded, never raised."""
        self._depth += 1

    @property
    def status(self):
        """0, or the exit status of the first signal received."""
        return 0 if self.received is None else EXIT_STATUS[self.received]
