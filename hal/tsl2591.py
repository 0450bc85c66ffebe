"""Driver for the ams TSL2591 light-to-digital converter on I2C, through smbus2.

Datasheet: ams "TSL25911 Light-to-Digital Converter", section "Register
Description" (register names and bit positions below are the datasheet's).
Lux follows the Adafruit TSL2591 Arduino library (``Adafruit_TSL2591.cpp``,
``calculateLux``, the formula it uses since its "alternate lux calculation 1",
issue #14 of that library)::

    cpl = (atime_ms * again) / LUX_DF            LUX_DF = 408.0
    lux = (ch0 - ch1) * (1 - ch1 / ch0) / cpl

with ``again`` the nominal gain (1, 25, 428, 9876), ``ch0`` the full-spectrum
channel and ``ch1`` the IR channel. Two cases the formula leaves open are
fixed here: ``ch0 == 0`` (0/0) and ``ch1 >= ch0`` (the product of two
negative factors would be a positive, meaningless lux) both give 0.0 lux:
nothing visible is left once the IR is subtracted. The result is never NaN.

Each :meth:`TSL2591.read` starts a fresh integration (AEN off, then on, which
clears STATUS AVALID), waits one integration time, polls AVALID with a bounded
time-out and reads the four channel bytes in one block read, so a value is
never stale: it was integrated after the call began. A read therefore takes
one integration time (100..600 ms), more with auto-range retries.

Saturation: a channel at the maximum count (36863 at 100 ms, 65535 otherwise)
is not a reading. With ``auto_range`` the driver steps one rung down the
ladder of settings (gain first, then integration time) and measures again;
without it, :class:`~minitaxis.errors.SensorSaturated` says what to change.
In low light, auto-range steps the gain up for the next read when the counts
would stay below half the maximum there (hysteresis: it steps down only at
saturation, so it cannot oscillate between two rungs).

Gain accuracy and auto-range: lux is computed with the *nominal* gains (25,
428, 9876 times the 1x gain, the Adafruit library's values), but a real
chip's gain ratios are typical values, not exact: they can differ from the
nominal ones by a few percent. With a fixed gain this is only a
constant scale error, which the learner (it compares consecutive readings)
does not see. But when auto-range changes the gain, the reading jumps by that
error although the light did not change, and the next comparison can flip the
learner's "improved" bit (one wrong state and reward per gain change; the
hysteresis keeps changes rare). Where that matters, fix the gain (no
auto-range) if the light's range allows, or measure the chip's ratios and
pass them as ``gain_scale``: ``{gain: actual / nominal}``, e.g.
``{25: 1.0, 428: 1.0, 9876: 1.0}``, 1.0 (nominal) for any gain not given;
the lux formula then uses ``gain * gain_scale[gain]``. To measure: under a
steady light, read the raw counts (``minitaxis probe`` prints them) at 1x and
at 25x with the same integration time, unsaturated;
``gain_scale[25] = (ch0 at 25x / ch0 at 1x) / 25``; then 428x against 25x,
``gain_scale[428] = gain_scale[25] * (ch0 at 428x / ch0 at 25x) / (428 / 25)``,
and 9876x against 428x likewise. No calibration values are built in: they
belong to one chip. (The integration times are nominal too; auto-range
changes the time only at 1x, on the way down from saturation.)

Example::

    from hal.tsl2591 import TSL2591
    with TSL2591(bus=7, gain=25, integration_ms=100, auto_range=True) as sensor:
        print(sensor.read(), "lux")
"""

import errno as _errno
import os
from typing import Any, Mapping, Optional, Tuple, Union

from minitaxis.errors import (BadParameter, SensorError, SensorNotFound, SensorSaturated,
                              SensorTimeout)
from minitaxis.ports import MonotonicClock, Sensor

# ----- registers (datasheet, "Register Description") ------------------------------------
_COMMAND_BIT = 0xA0  # Command Register: CMD (bit 7) | TRANSACTION 01 "normal operation" (6:5)
_SPECIAL_FUNCTION = 0xE0  # Command Register: CMD | TRANSACTION 11 "special function"
_SF_CLEAR_INTERRUPTS = 0x07  # special function 0x07: clear ALS and no-persist ALS interrupts
_REGISTER_ENABLE = 0x00  # Enable Register (0x00)
_REGISTER_CONTROL = 0x01  # Control Register (0x01): AGAIN bits 5:4, ATIME bits 2:0
_REGISTER_ID = 0x12  # ID Register (0x12)
_REGISTER_STATUS = 0x13  # Status Register (0x13)
_REGISTER_C0DATAL = 0x14  # ALS Data Registers (0x14-0x17): C0DATAL, C0DATAH, C1DATAL, C1DATAH
_ENABLE_POWEROFF = 0x00
_ENABLE_PON = 0x01  # Enable Register bit 0: power on
_ENABLE_AEN = 0x02  # Enable Register bit 1: ALS enable (integrate)
_STATUS_AVALID = 0x01  # Status Register bit 0: an integration completed since AEN was set
_CHIP_ID = 0x50  # ID Register value of a TSL2591
_GAIN_FIELD = {1: 0x00, 25: 0x10, 428: 0x20, 9876: 0x30}  # Control Register AGAIN
_MAX_COUNT_100MS = 36863  # maximum ALS count at 100 ms (Adafruit library, datasheet)
_MAX_COUNT = 65535  # maximum ALS count at 200..600 ms

# ----- lux formula constants (Adafruit TSL2591 library) -------------------------------
LUX_DF = 408.0
"""Device factor of the Adafruit lux formula, ``cpl = atime_ms * again / LUX_DF``."""

# ----- timing and robustness ------------------------------------------------------------
_VALID_TIMEOUT_FACTOR = 2.0  # wait at most this many integration times for AVALID ...
_VALID_TIMEOUT_MARGIN_S = 0.05  # ... plus this, before giving up
_POLL_S = 0.005  # STATUS polling period once the integration time has passed
_RETRY_DELAY_S = 0.01  # pause before retrying a failed I2C transaction
_AUTO_UP_FRACTION = 0.5  # step sensitivity up only if counts stay below this share of max

# ----- public settings ----------------------------------------------------------------
DEFAULT_ADDRESS = 0x29
"""The TSL2591's fixed 7-bit I2C address."""
GAIN_LOW = 1
"""Low gain (1x)."""
GAIN_MED = 25
"""Medium gain (25x)."""
GAIN_HIGH = 428
"""High gain (428x)."""
GAIN_MAX = 9876
"""Maximum gain (9876x)."""
GAINS = (GAIN_LOW, GAIN_MED, GAIN_HIGH, GAIN_MAX)
"""The four gains, lowest first."""
INTEGRATION_TIMES_MS = (100, 200, 300, 400, 500, 600)
"""Integration times in ms; ATIME field = ms / 100 - 1."""
GAIN_SCALE_RANGE = (0.5, 2.0)
"""Accepted ``gain_scale`` factors (exclusive): a chip's gains are within a few percent of
nominal, so a factor outside this range is a mistake (e.g. a ratio given instead)."""

_BUS_METHODS = ("read_byte_data", "write_byte_data", "read_i2c_block_data", "write_byte")


def max_count(integration_ms: int) -> int:
    """The saturation count of either channel at an integration time."""
    return _MAX_COUNT_100MS if integration_ms == 100 else _MAX_COUNT


def lux(ch0: int, ch1: int, gain: int, integration_ms: int) -> float:
    """Lux from the two channel counts at a setting (the formula of the module docstring)."""
    if ch0 == 0 or ch1 >= ch0:
        return 0.0
    cpl = (integration_ms * gain) / LUX_DF
    return (ch0 - ch1) * (1.0 - ch1 / ch0) / cpl


def _errno_text(err):
    code = getattr(err, "errno", None)
    if code is None:
        return "no errno (%s)" % (err,)
    return "errno %d (%s, %s)" % (code, _errno.errorcode.get(code, "?"), os.strerror(code))


def _open_bus(bus):
    """(bus object, whether we own it, a name for messages) for an int, path or object."""
    if all(callable(getattr(bus, m, None)) for m in _BUS_METHODS):
        return bus, False, str(getattr(bus, "name", None) or type(bus).__name__)
    if isinstance(bus, bool) or not isinstance(bus, (int, str)) or \
            (isinstance(bus, int) and bus < 0) or (isinstance(bus, str) and not bus):
        raise BadParameter("bus=%r is invalid: expected an I2C bus number (7 for /dev/i2c-7), "
                           "a device path or an smbus2.SMBus-like object" % (bus,))
    path = "/dev/i2c-%d" % bus if isinstance(bus, int) else bus
    try:
        import smbus2
    except ImportError:
        from hal.optional_packages import SensorPackageMissing, needs

        raise SensorPackageMissing(needs("the TSL2591 driver", "smbus2", "hal"), "smbus2",
                                   "hal") from None
    try:
        return smbus2.SMBus(bus), True, path
    except FileNotFoundError:
        raise SensorNotFound(
            "I2C bus %r does not exist (%s not found): list the buses with `i2cdetect -l` "
            "(package i2c-tools) and check the i2c-dev kernel module is loaded "
            "(`sudo modprobe i2c-dev`)" % (bus, path))
    except PermissionError:
        raise SensorError(
            "no permission to open %s: add your user to the i2c group "
            "(`sudo usermod -aG i2c $USER`, then log in again) or add a udev rule" % path)
    except OSError as e:
        raise SensorError("cannot open I2C bus %s: %s" % (path, _errno_text(e)))


class TSL2591(Sensor):
    """A TSL2591 light sensor; :meth:`read` returns lux.

    :param bus: an I2C bus number (``7`` for ``/dev/i2c-7``), a device path, or an
        open object with the ``smbus2.SMBus`` methods ``read_byte_data``,
        ``write_byte_data``, ``read_i2c_block_data`` and ``write_byte`` (which the
        driver then does not close).
    :param int address: the chip's 7-bit I2C address.
    :param int gain: one of :data:`GAINS`.
    :param int integration_ms: one of :data:`INTEGRATION_TIMES_MS`; with auto-range,
        the longest time it may use.
    :param bool auto_range: step gain/time on saturation and in low light.
    :param int retries: extra attempts of a failed I2C transaction before giving up.
    :param float valid_timeout_s: longest wait for AVALID after starting an
        integration (default twice the integration time plus 50 ms).
    :param clock: a clock port (``now()``, ``sleep_until(t)``); real time by default.
    :param gain_scale: ``{gain: actual gain / nominal gain}`` of this chip, measured
        (see the module docstring); a gain not given is nominal (1.0). Default: all nominal.
    """

    unit = "lux"
    """The unit of :meth:`read`'s readings."""

    def __init__(self, bus: Union[int, str, Any] = 1, address: int = DEFAULT_ADDRESS,
                 gain: int = GAIN_MED, integration_ms: int = 100, auto_range: bool = False,
                 retries: int = 3, valid_timeout_s: Optional[float] = None,
                 clock: Any = None, gain_scale: Optional[Mapping[int, float]] = None) -> None:
        if isinstance(address, bool) or not isinstance(address, int) or not 0x03 <= address <= 0x77:
            raise BadParameter("address=%r is invalid: expected a 7-bit I2C address 0x03..0x77 "
                               "(the TSL2591 is at 0x29)" % (address,))
        self._check_gain(gain)
        self._check_time(integration_ms)
        if isinstance(retries, bool) or not isinstance(retries, int) or not 0 <= retries <= 100:
            raise BadParameter("retries=%r is invalid: expected an integer 0..100" % (retries,))
        if valid_timeout_s is not None and (isinstance(valid_timeout_s, bool) or
                                            not isinstance(valid_timeout_s, (int, float)) or
                                            not 0 < valid_timeout_s < 60):
            raise BadParameter("valid_timeout_s=%r is invalid: expected seconds in (0, 60)"
                               % (valid_timeout_s,))
        self._gain_scale = self._check_gain_scale(gain_scale)
        self._clock = MonotonicClock() if clock is None else clock
        self._address = address
        self._retries = retries
        self._valid_timeout_s = valid_timeout_s
        self._auto_range = bool(auto_range)
        self._max_time_ms = integration_ms
        self._gain = gain
        self._time_ms = integration_ms
        self.last_counts = None
        """(ch0, ch1) of the last measurement, or ``None``."""
        self.last_setting = None
        """(gain, integration_ms) of the last measurement (auto-range may since have moved on)."""
        self._bus, self._owns_bus, self.bus_name = _open_bus(bus)
        try:
            self._check_id()
            self._write_u8(_REGISTER_ENABLE, _ENABLE_POWEROFF)
            self._write_control()
            self._io("clear interrupts", self._bus.write_byte, self._address,
                     _SPECIAL_FUNCTION | _SF_CLEAR_INTERRUPTS)
            self._write_u8(_REGISTER_ENABLE, _ENABLE_PON)
        except BaseException:
            self._close_bus()
            raise

    # ----- bus primitives ---------------------------------------------------------------

    def _where(self):
        return "TSL2591 at 0x%02x on %s" % (self._address, self.bus_name)

    def _io(self, what, fn, *args):
        """``fn(*args)`` with bounded retries on OSError; then a SensorError."""
        for attempt in range(self._retries + 1):
            try:
                return fn(*args)
            except OSError as e:
                last = e
                if attempt < self._retries:
                    self._clock.sleep_until(self._clock.now() + _RETRY_DELAY_S)
        err = SensorError("%s: %s failed %d time(s), last with %s: check the wiring "
                          "(SDA, SCL, 3.3 V, GND) and that nothing else holds the bus"
                          % (self._where(), what, self._retries + 1, _errno_text(last)))
        err.errno = getattr(last, "errno", None)
        raise err

    def _read_u8(self, register):
        return self._io("read of register 0x%02x" % register, self._bus.read_byte_data,
                        self._address, _COMMAND_BIT | register)

    def _write_u8(self, register, value):
        self._io("write of 0x%02x to register 0x%02x" % (value, register),
                 self._bus.write_byte_data, self._address, _COMMAND_BIT | register, value)

    def _read_block(self, register, length):
        return self._io("block read of %d bytes at 0x%02x" % (length, register),
                        self._bus.read_i2c_block_data, self._address, _COMMAND_BIT | register,
                        length)

    # ----- start-up ---------------------------------------------------------------------

    def _check_id(self):
        try:
            found = self._read_u8(_REGISTER_ID)
        except SensorError as e:
            err = SensorNotFound(
                "no TSL2591 answered at address 0x%02x on %s (%s): check the wiring and power, "
                "and that `i2cdetect -y -r N` on this bus shows 29"
                % (self._address, self.bus_name, _errno_text(e)))
            err.errno = e.errno
            raise err
        if found != _CHIP_ID:
            raise SensorNotFound(
                "the chip at address 0x%02x on %s has ID 0x%02x, expected 0x%02x (TSL2591): "
                "check that this is the right bus and address and that the board is a TSL2591"
                % (self._address, self.bus_name, found, _CHIP_ID))
        self.chip_id = found
        """The ID register's value (0x50)."""

    def _write_control(self):
        self._write_u8(_REGISTER_CONTROL, _GAIN_FIELD[self._gain] | (self._time_ms // 100 - 1))

    # ----- settings -----------------------------------------------------------------------

    @staticmethod
    def _check_gain(gain):
        if isinstance(gain, bool) or gain not in GAINS:
            raise BadParameter("gain=%r is invalid: expected one of %s"
                               % (gain, ", ".join(map(str, GAINS))))

    @staticmethod
    def _check_gain_scale(scale):
        out = dict((g, 1.0) for g in GAINS)
        if scale is None:
            return out
        if not hasattr(scale, "items"):
            raise BadParameter("gain_scale=%r is invalid: expected a mapping {gain: factor}, "
                               "e.g. {25: 1.0}" % (scale,))
        low, high = GAIN_SCALE_RANGE
        for gain, factor in scale.items():
            if isinstance(gain, bool) or gain not in GAINS:
                raise BadParameter("gain_scale: gain %r is invalid: expected one of %s"
                                   % (gain, ", ".join(map(str, GAINS))))
            if isinstance(factor, bool) or not isinstance(factor, (int, float)) \
                    or not low < factor < high:
                raise BadParameter("gain_scale[%d]=%r is invalid: expected the measured actual/"
                                   "nominal gain, a factor between %g and %g (near 1)"
                                   % (gain, factor, low, high))
            out[gain] = float(factor)
        return out

    @property
    def gain_scale(self) -> dict:
        """``{gain: actual / nominal}`` used by the lux formula (1.0: nominal)."""
        return dict(self._gain_scale)

    @staticmethod
    def _check_time(ms):
        if isinstance(ms, bool) or ms not in INTEGRATION_TIMES_MS:
            raise BadParameter("integration_ms=%r is invalid: expected one of %s"
                               % (ms, ", ".join(map(str, INTEGRATION_TIMES_MS))))

    @property
    def address(self) -> int:
        """The I2C address."""
        return self._address

    @property
    def gain(self) -> int:
        """The current gain (1, 25, 428 or 9876); auto-range may change it."""
        return self._gain

    @gain.setter
    def gain(self, value: int) -> None:
        self._check_gain(value)
        self._gain = value
        self._write_control()

    @property
    def integration_ms(self) -> int:
        """The current integration time in ms; auto-range may shorten it."""
        return self._time_ms

    @integration_ms.setter
    def integration_ms(self, value: int) -> None:
        self._check_time(value)
        self._time_ms = value
        self._max_time_ms = value
        self._write_control()

    @property
    def auto_range(self) -> bool:
        """Whether gain/time follow the light (see the module docstring)."""
        return self._auto_range

    @auto_range.setter
    def auto_range(self, value: bool) -> None:
        self._auto_range = bool(value)

    @property
    def min_interval_s(self) -> float:
        """The shortest sensible decision interval: the longest integration time, in s."""
        return self._max_time_ms / 1000.0

    def describe(self) -> str:
        """One line: what this sensor is and how it is set."""
        calibrated = ", ".join("%dx*%g" % (g, f) for g, f in sorted(self._gain_scale.items())
                               if f != 1.0)
        return ("TSL2591 (ID 0x%02x) at 0x%02x on %s, gain %dx, integration %d ms, auto-range %s%s"
                % (self.chip_id, self._address, self.bus_name, self._gain, self._time_ms,
                   "on" if self._auto_range else "off",
                   ", gain scale " + calibrated if calibrated else ""))

    # ----- measurement ----------------------------------------------------------------------

    def _measure(self):
        """Counts of one fresh integration at the current setting."""
        self._write_u8(_REGISTER_ENABLE, _ENABLE_PON)  # stop: clears AVALID
        self._write_u8(_REGISTER_ENABLE, _ENABLE_PON | _ENABLE_AEN)  # start a new integration
        clock = self._clock
        start = clock.now()
        atime_s = self._time_ms / 1000.0
        timeout = self._valid_timeout_s
        if timeout is None:
            timeout = _VALID_TIMEOUT_FACTOR * atime_s + _VALID_TIMEOUT_MARGIN_S
        clock.sleep_until(start + min(atime_s, timeout))
        while not self._read_u8(_REGISTER_STATUS) & _STATUS_AVALID:
            if clock.now() - start >= timeout:
                raise SensorTimeout(
                    "%s: no completed integration (STATUS AVALID) within %.3f s at %d ms: the "
                    "chip may be browning out or stuck; check its 3.3 V supply or power-cycle it"
                    % (self._where(), timeout, self._time_ms))
            clock.sleep_until(clock.now() + _POLL_S)
        data = self._read_block(_REGISTER_C0DATAL, 4)
        if len(data) != 4:
            raise SensorError("%s: block read returned %d bytes, expected 4"
                              % (self._where(), len(data)))
        counts = (data[0] | data[1] << 8, data[2] | data[3] << 8)
        self.last_counts = counts
        self.last_setting = (self._gain, self._time_ms)
        return counts

    def _ladder(self):
        """Settings ordered by sensitivity: (1x, 100 ms) .. (1x, T), (25x, T) .. (9876x, T)."""
        top = self._max_time_ms
        return [(1, ms) for ms in INTEGRATION_TIMES_MS if ms <= top] + \
               [(g, top) for g in GAINS[1:]]

    def _rung(self, ladder):
        """Index of the current setting, or of the most sensitive rung below it."""
        here = self._gain * self._time_ms
        return max(i for i, (g, ms) in enumerate(ladder) if g * ms <= here or i == 0)

    def _set(self, gain, ms):
        self._gain = gain
        self._time_ms = ms
        self._write_control()

    @property
    def raw_luminosity(self) -> Tuple[int, int]:
        """(ch0, ch1) counts of one fresh integration (no saturation check)."""
        return self._measure()

    def read(self) -> float:
        """One fresh reading in lux; see the module docstring for saturation handling."""
        while True:
            ch0, ch1 = self._measure()
            limit = max_count(self._time_ms)
            if ch0 < limit and ch1 < limit:
                value = lux(ch0, ch1, self._gain * self._gain_scale[self._gain], self._time_ms)
                if self._auto_range:
                    self._maybe_step_up(ch0, ch1)
                return value
            if not self._auto_range:
                raise SensorSaturated(
                    "%s saturated: counts ch0=%d ch1=%d reached the maximum %d at gain %dx, "
                    "%d ms: lower the gain or the integration time, or turn on auto-range "
                    "(gain=, integration_ms=, auto_range=True; on the command line --gain, "
                    "--integration-ms, --auto-range)"
                    % (self._where(), ch0, ch1, limit, self._gain, self._time_ms))
            ladder = self._ladder()
            i = self._rung(ladder)
            if ladder[i] != (self._gain, self._time_ms):  # off the ladder (set by hand)
                self._set(*ladder[i])
                continue
            if i == 0:
                raise SensorSaturated(
                    "%s saturated even at gain 1x and 100 ms (ch0=%d ch1=%d): the light is "
                    "brighter than the TSL2591 can measure: add a diffuser or a "
                    "neutral-density filter" % (self._where(), ch0, ch1))
            self._set(*ladder[i - 1])

    def _maybe_step_up(self, ch0, ch1):
        ladder = self._ladder()
        i = self._rung(ladder)
        if i + 1 >= len(ladder):
            return
        gain, ms = ladder[i + 1]
        factor = (gain * ms) / float(self._gain * self._time_ms)
        if max(ch0, ch1) * factor < _AUTO_UP_FRACTION * max_count(ms):
            self._set(gain, ms)

    # ----- life cycle -------------------------------------------------------------------------

    def _close_bus(self):
        if self._owns_bus and self._bus is not None:
            self._bus.close()
        self._bus = None

    def close(self) -> None:
        """Power the chip down (best effort) and close the bus if the driver opened it."""
        if self._bus is None:
            return
        try:
            self._bus.write_byte_data(self._address, _COMMAND_BIT | _REGISTER_ENABLE,
                                      _ENABLE_POWEROFF)
        except OSError:
            pass
        self._close_bus()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
