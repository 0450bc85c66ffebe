"""SerialSensor through real pyserial against a pseudo-terminal device (hal.emulated_serial)."""

import pytest

from hal.serial_sensor import SerialSensor
from minitaxis.errors import BadParameter, SensorError, SensorNotFound, SensorTimeout


def send(device, data):
    """Write bytes and wait until all of them are readable on the port."""
    before = device.pending()
    device.write(data)
    assert device.wait_delivered(before + len(data))


def test_normal_lines_from_a_device_thread(device):
    with SerialSensor(device.port, timeout=2.0) as sensor:
        device.stream([float(i) for i in range(1, 200)], period_s=0.01)
        values = [sensor.read() for _ in range(5)]
    assert all(1.0 <= v <= 199.0 for v in values)
    assert values == sorted(values) and len(set(values)) == 5  # each read is a newer line


def test_a_burst_gives_the_freshest_complete_line_then_the_next_line_is_awaited(device):
    with SerialSensor(device.port, timeout=2.0) as sensor:
        send(device, b"1\n2\n3.5\n")
        assert sensor.read() == 3.5
        assert sensor.lines == 3 and sensor.last_line == "3.5"
        device.play([("sleep", 0.05), ("line", "4")])  # nothing buffered: wait for it
        assert sensor.read() == 4.0


def test_a_partial_line_waits_for_its_end(device):
    with SerialSensor(device.port, timeout=2.0) as sensor:
        send(device, b"5\n6")
        assert sensor.read() == 5.0
        device.play([("sleep", 0.05), ("bytes", b"7\r\n")])
        assert sensor.read() == 67.0  # "6" + "7\r\n" is one line


def test_lines_from_before_the_port_was_opened_are_not_fresh(device):
    send(device, b"99\n")
    with SerialSensor(device.port, timeout=2.0) as sensor:
        send(device, b"1\n")
        assert sensor.read() == 1.0
        assert sensor.lines == 1


def test_fields_of_comma_separated_lines(device):
    with SerialSensor(device.port, field=1, timeout=2.0) as sensor:
        send(device, b"1000, 123.5 ,x\n")
        assert sensor.read() == 123.5
    with SerialSensor(device.port, field=-1, timeout=2.0) as sensor:
        send(device, b"1,2,3e2\n")
        assert sensor.read() == 300.0
    with SerialSensor(device.port, field=2, timeout=2.0) as sensor:
        send(device, b"1,2\n8,9,10\n")  # the first lacks field 2
        assert sensor.read() == 10.0
        assert sensor.bad_lines == 1


def test_garbage_is_skipped_and_counted_never_nan(device):
    with SerialSensor(device.port, timeout=2.0) as sensor:
        send(device, b"abc\nnan\ninf\n-inf\n\xff\xfe\n1,2\n\n  \r\n42\n")
        assert sensor.read() == 42.0
        assert sensor.bad_lines == 6  # blank lines are not counted
        send(device, b"43\nnan\n")  # newest line malformed: the newest valid one wins
        assert sensor.read() == 43.0
        assert sensor.bad_lines == 7


def test_too_many_malformed_lines_in_a_row_is_an_error(device):
    with SerialSensor(device.port, timeout=2.0, max_bad_lines=3, baudrate=9600) as sensor:
        send(device, b"x\ny\n5\nz\nw\n")  # two, a good one, two: never three in a row
        assert sensor.read() == 5.0
        send(device, b"q\n")  # the third in a row
        with pytest.raises(SensorError) as e:
            sensor.read()
        msg = str(e.value)
        for word in (device.port, "3 malformed lines in a row", "b'q'", "9600", "baud rate"):
            assert word in msg
        assert not isinstance(e.value, SensorTimeout)


def test_noise_without_newlines_is_a_malformed_line_not_a_memory_leak(device):
    with SerialSensor(device.port, timeout=2.0, max_bad_lines=2, max_line_bytes=64) as sensor:
        send(device, b"\xaa" * 100)  # no newline: dropped once longer than a line may be
        send(device, b"\n7\n")
        assert sensor.read() == 7.0
        assert sensor.bad_lines == 1
        send(device, bytes(range(1, 10)) * 20)  # a wrong baud rate: two overlong lines
        with pytest.raises(SensorError) as e:
            sensor.read()
        assert "2 malformed lines in a row" in str(e.value)


def test_silence_is_a_time_out_naming_the_port(device):
    with SerialSensor(device.port, timeout=0.2) as sensor:
        with pytest.raises(SensorTimeout) as e:
            sensor.read()
        assert device.port in str(e.value) and "0.2 s" in str(e.value)
        send(device, b"3\n")  # it recovers when the device speaks again
        assert sensor.read() == 3.0


def test_a_disconnect_is_a_sensor_error(device):
    sensor = SerialSensor(device.port, timeout=2.0)
    send(device, b"1\n")
    assert sensor.read() == 1.0
    device.play([("sleep", 0.05), ("disconnect",)])
    with pytest.raises(SensorError) as e:
        sensor.read()
    assert not isinstance(e.value, SensorTimeout)
    assert device.port in str(e.value) and "unplugged" in str(e.value)
    with pytest.raises(SensorError):
        sensor.read()  # still failing, never a stale 1.0
    sensor.close()


def test_close_and_context_manager(device):
    with SerialSensor(device.port) as sensor:
        pass
    with pytest.raises(SensorError):
        sensor.read()
    sensor.close()  # twice is fine


def test_a_port_that_does_not_exist_is_not_found():
    with pytest.raises(SensorNotFound) as e:
        SerialSensor("/dev/ttyNOPE-minitaxis")
    assert "/dev/ttyNOPE-minitaxis" in str(e.value) and "ls /dev/ttyACM*" in str(e.value)


def test_a_pyserial_url_works():
    sensor = SerialSensor("loop://", timeout=0.5)
    try:
        sensor._serial.write(b"12.5\n")  # loop:// echoes what is written: the test's device
        assert sensor.read() == 12.5
    finally:
        sensor.close()


@pytest.mark.parametrize("kwargs", [
    dict(port=""), dict(port=3), dict(baudrate=0), dict(baudrate=True), dict(baudrate="9600"),
    dict(field=1.0), dict(field=True), dict(timeout=0), dict(timeout=float("nan")),
    dict(max_bad_lines=0), dict(max_line_bytes=0),
])
def test_bad_arguments_are_bad_parameters(kwargs):
    kwargs.setdefault("port", "loop://")
    with pytest.raises(BadParameter) as e:
        SerialSensor(**kwargs)
    assert "expected" in str(e.value)
