"""A sensor on a serial line (pyserial): a microcontroller printing one reading per line.

Any board that prints readings as text lines works, e.g. an Arduino sketch
doing ``Serial.println(analogRead(A0));`` or ``Serial.print(t); Serial.print(',');
Serial.println(lux);`` (then ``field=1``).

=================  ==================================================================
behaviour          rule
=================  ==================================================================
freshness          :meth:`SerialSensor.read` drains everything buffered and returns the
                   newest complete, valid line; with none, it waits for the next one
                   up to ``timeout`` seconds, then raises ``SensorTimeout``. Input
                   buffered before the port was opened is discarded.
line format        bytes up to ``\\n``; a trailing ``\\r`` and surrounding blanks are
                   ignored; empty lines are skipped silently
field              ``None``: the whole line is the number; an int ``k``: field ``k``
                   (0 is the first, -1 the last) of the comma-separated line
malformed lines    not a finite number (``nan``/``inf`` included), missing field,
                   undecodable bytes, or longer than ``max_line_bytes``: skipped and
                   counted (:attr:`~SerialSensor.bad_lines`); ``max_bad_lines`` in a row
                   raise ``SensorError`` (a wrong baud rate or field looks like this)
port failure       an unplugged device or a closed port raises ``SensorError``
=================  ==================================================================
"""

import math
import time
from typing import Optional

from minitaxis.errors import BadParameter, SensorError, SensorNotFound, SensorTimeout
from minitaxis.ports import Sensor

DEFAULT_BAUDRATE = 115200
MAX_BAUDRATE = 12000000  # beyond what any UART (or termios) runs at: a typo, not a baud rate
DEFAULT_TIMEOUT_S = 1.0
DEFAULT_MAX_BAD_LINES = 10
DEFAULT_MAX_LINE_BYTES = 256
_MAX_DRAIN_PASSES = 64  # bound on draining a device that never stops sending
_WAIT_SLICE_S = 0.05  # the port's read time-out: waits are made of slices this long


def _shown(raw):
    text = repr(bytes(raw[:60]))
    return text if len(raw) <= 60 else text + "..."


class SerialSensor(Sensor):
    """Readings from text lines on a serial port; see the module docstring.

    ``SerialSensor(port, baudrate=115200, field=None, timeout=1.0,
    max_bad_lines=10, max_line_bytes=256)``: ``port`` is a device
    (``/dev/ttyACM0``) or any pyserial URL (``loop://``, ``socket://host:port``).
    Use as a context manager or call :meth:`close`.
    """

    def __init__(self, port: str, baudrate: int = DEFAULT_BAUDRATE, field: Optional[int] = None,
                 timeout: float = DEFAULT_TIMEOUT_S, max_bad_lines: int = DEFAULT_MAX_BAD_LINES,
                 max_line_bytes: int = DEFAULT_MAX_LINE_BYTES) -> None:
        if not isinstance(port, str) or not port:
            raise BadParameter("port=%r is invalid: expected a device such as '/dev/ttyACM0' "
                               "or a pyserial URL" % (port,))
        if isinstance(baudrate, bool) or not isinstance(baudrate, int) or baudrate <= 0 \
                or baudrate > MAX_BAUDRATE:
            raise BadParameter("baudrate=%r is invalid: expected a positive integer up to %d, "
                               "such as 115200" % (baudrate, MAX_BAUDRATE))
        if field is not None and (isinstance(field, bool) or not isinstance(field, int)):
            raise BadParameter("field=%r is invalid: expected None (whole line) or a field index "
                               "(0 is the first)" % (field,))
        if isinstance(timeout, bool) or not isinstance(timeout, (int, float)) \
                or not 0 < timeout < 3600:
            raise BadParameter("timeout=%r is invalid: expected seconds in (0, 3600)" % (timeout,))
        for name, value in (("max_bad_lines", max_bad_lines), ("max_line_bytes", max_line_bytes)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise BadParameter("%s=%r is invalid: expected an integer >= 1" % (name, value))
        self.port = port
        self.baudrate = baudrate
        self.field = field
        self.timeout = float(timeout)
        self.max_bad_lines = max_bad_lines
        self.max_line_bytes = max_line_bytes
        self.lines = 0
        """Valid lines seen (used or superseded by a newer one)."""
        self.bad_lines = 0
        """Malformed lines skipped since the port was opened."""
        self.last_line = None
        """The text of the line behind the last reading."""
        self._consecutive_bad = 0
        self._last_bad = b""
        self._buf = bytearray()
        try:
            import serial
        except ImportError:
            from hal.optional_packages import SensorPackageMissing, needs

            raise SensorPackageMissing(needs("the serial sensor", "pyserial", "hal"), "pyserial",
                                       "hal") from None
        self._exception = serial.SerialException
        try:
            self._serial = serial.serial_for_url(port, baudrate=baudrate, timeout=_WAIT_SLICE_S)
        except (serial.SerialException, OSError, ValueError) as e:
            raise self._open_error(e)
        try:
            self._serial.reset_input_buffer()  # nothing from before the open counts as fresh
        except (serial.SerialException, OSError) as e:
            self._serial.close()
            raise SensorError("serial sensor on %s: cannot flush the input: %s" % (port, e))

    def _open_error(self, e):
        code = getattr(e, "errno", None)
        if code == 2:
            return SensorNotFound(
                "serial port %r does not exist: check the cable and look for the device with "
                "`ls /dev/ttyACM* /dev/ttyUSB*`" % (self.port,))
        if code == 13:
            return SensorError(
                "no permission to open serial port %r: add your user to the dialout group "
                "(`sudo usermod -aG dialout $USER`, then log in again)" % (self.port,))
        return SensorError("cannot open serial port %r: %s" % (self.port, e))

    def describe(self) -> str:
        """One line: the port, the baud rate and which field is read."""
        field = "the whole line" if self.field is None else "field %d of comma-separated lines" \
            % self.field
        return "serial sensor on %s at %d baud, reading %s" % (self.port, self.baudrate, field)

    # ----- reading ---------------------------------------------------------------------

    def _fill(self, wait_s):
        """Append what is buffered; if ``wait_s`` > 0 and nothing is, wait that long for bytes."""
        ser = self._serial
        try:
            if wait_s > 0 and not ser.in_waiting:
                # the port's time-out is one slice: read(1) returns at the first byte
                deadline = time.monotonic() + wait_s
                while True:
                    byte = ser.read(1)
                    if byte or time.monotonic() >= deadline:
                        break
                self._buf += byte
            for _ in range(_MAX_DRAIN_PASSES):
                n = ser.in_waiting
                if not n:
                    break
                self._buf += ser.read(n)
        except (self._exception, OSError, TypeError, AttributeError) as e:
            # pyserial raises TypeError/AttributeError on a port closed under it
            raise SensorError("serial sensor on %s: the port failed (%s): was the device "
                              "unplugged?" % (self.port, e))

    def _parse(self, raw):
        """The number in one line, or None if malformed (blank lines: the string "")."""
        try:
            text = raw.decode("utf-8").strip()
        except UnicodeDecodeError:
            return None
        if not text:
            return ""
        if self.field is not None:
            parts = text.split(",")
            try:
                text = parts[self.field].strip()
            except IndexError:
                return None
        try:
            value = float(text)
        except ValueError:
            return None
        return value if math.isfinite(value) else None

    def _take(self):
        """Consume the complete lines buffered; the newest valid (value, text) or None."""
        newest = None
        *lines, rest = bytes(self._buf).split(b"\n")
        self._buf = bytearray(rest)
        if len(self._buf) > self.max_line_bytes:  # a "line" that never ends is noise:
            noise = bytes(self._buf)  # one malformed line per max_line_bytes of it
            lines.extend(noise[i:i + self.max_line_bytes + 1]
                         for i in range(0, len(noise) - self.max_line_bytes,
                                        self.max_line_bytes + 1))
            self._buf = bytearray()
        for raw in lines:
            if len(raw) > self.max_line_bytes:
                value = None
            else:
                value = self._parse(raw)
            if value == "":
                continue
            if value is None:
                self.bad_lines += 1
                self._consecutive_bad += 1
                self._last_bad = raw
            else:
                self.lines += 1
                self._consecutive_bad = 0
                newest = (value, raw.decode("utf-8").strip())
        if self._consecutive_bad >= self.max_bad_lines:
            self._consecutive_bad = 0
            raise SensorError(
                "serial sensor on %s: %d malformed lines in a row (last %s): expected %s; check "
                "the baud rate (%d) and the field" % (
                    self.port, self.max_bad_lines, _shown(self._last_bad),
                    "one number per line" if self.field is None
                    else "a number in field %d of comma-separated lines" % self.field,
                    self.baudrate))
        return newest

    def read(self) -> float:
        """The freshest reading (see the module docstring)."""
        if self._serial is None:
            raise SensorError("serial sensor on %s is closed" % (self.port,))
        deadline = time.monotonic() + self.timeout
        self._fill(0)
        got = self._take()
        while got is None:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                raise SensorTimeout(
                    "serial sensor on %s: no complete reading within %.3g s: check that the "
                    "device prints one reading per line at %d baud"
                    % (self.port, self.timeout, self.baudrate))
            self._fill(remaining)
            got = self._take()
        value, self.last_line = got
        return value

    # ----- life cycle ----------------------------------------------------------------

    def close(self) -> None:
        """Close the port (safe to call twice)."""
        if getattr(self, "_serial", None) is not None:
            try:
                self._serial.close()
            finally:
                self._serial = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
