"""ROS 2 names fuzzed: one check (hal.ros2.names) before any middleware call, on both transports.

The rules are rmw's: every name our check accepts, real rclpy's own validators
accept too, and every one it refuses they refuse (or it is longer than rmw
allows); the accepted ones are then really created on a real Cyclone DDS
participant and a real rclpy node (loopback, a domain id of the test's own),
and a message goes through. A refused name is one short line and never
reaches the middleware (a 65,536-character one used to crash Cyclone DDS with
a segmentation fault).
"""

import sys

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import ros2_helpers as helpers

helpers.require("cyclonedds")
helpers.require("rclpy", "pip install -e '.[test]' (ros-jazzy-rclpy: x86_64 Linux, "
                         "CPython 3.10-3.12)")

from rclpy.exceptions import InvalidNamespaceException, InvalidTopicNameException  # noqa: E402
from rclpy.validate_full_topic_name import validate_full_topic_name  # noqa: E402
from rclpy.validate_namespace import validate_namespace  # noqa: E402

from hal.ros2 import contract, messages, names, transport  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402

_TOKEN = st.from_regex(r"\A[A-Za-z_][A-Za-z0-9_]{0,12}\Z")
_NOISE = st.text(alphabet=st.sampled_from("/_-.~{} 1aZ\x00\u00e4"), max_size=6)
_PARTS = st.lists(st.one_of(_TOKEN, _TOKEN, _NOISE), min_size=0, max_size=8)


@st.composite
def candidate(draw):
    """Names near the rules: mostly tokens, some noise, sometimes far too long."""
    parts = draw(_PARTS)
    text = draw(st.sampled_from(["/", "", "//"])) + "/".join(parts) + draw(
        st.sampled_from(["", "", "/"]))
    if draw(st.integers(0, 9)) == 0:  # around and far beyond the length limits
        text = "/" + "a" * draw(st.sampled_from([243, 244, 245, 246, 247, 300, 65536]))
    return text


def _rmw_accepts_topic(name):
    try:
        validate_full_topic_name(name)
    except InvalidTopicNameException:
        return False
    return True


def _rmw_accepts_namespace(name):
    try:
        validate_namespace(name)
    except InvalidNamespaceException:
        return False
    return True


def _refused(fn, *args):
    try:
        return fn(*args)
    except BadParameter as e:
        message = str(e)
        assert "\n" not in message and len(message) < 400, message
        return None


@settings(max_examples=300, deadline=None)
@given(candidate())
def test_our_topic_rules_are_rmws(text):
    full = _refused(names.topic, text)
    if text.startswith("/") and "\x00" not in text:
        # absolute: ours accepts it exactly when rmw does, unchanged (rmw reads a C string, so
        # it sees a name with a NUL only up to the NUL, which ours refuses)
        assert (full is not None) == _rmw_accepts_topic(text), text
        assert full in (None, text)
    elif full is not None:
        assert _rmw_accepts_topic(full)


@settings(max_examples=200, deadline=None)
@given(candidate())
def test_our_namespace_rules_are_rmws(text):
    ns = _refused(names.namespace, text)
    if ns is not None:
        assert _rmw_accepts_namespace(ns or "/"), text
        assert len(ns) <= names.MAX_NAMESPACE_LENGTH
    elif text.strip("/") and "//" not in text.strip("/") and "\x00" not in text:
        # refused: rmw refuses it too
        assert not _rmw_accepts_namespace("/" + text.strip("/")), text


@given(st.one_of(st.integers(-10 ** 30, 10 ** 30), st.text(max_size=30), st.floats(),
                 st.booleans(), st.none(), st.just("9" * 5000)))
def test_domain_ids_are_0_to_232_or_one_line(value):
    got = _refused(names.domain_id, value, {})
    if got is not None:
        assert 0 <= got <= names.MAX_DOMAIN_ID


@pytest.fixture(params=["dds", "rclpy"])
def real_transport(request, loopback):
    tr = transport.open_transport(request.param, helpers.domain_id())
    yield tr
    tr.close()


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(text=candidate())
def test_random_names_on_both_real_transports(real_transport, text):
    """Accepted: the endpoints are made for real; refused: BadParameter before the middleware."""
    full = _refused(names.topic, text)
    if full is None:
        with pytest.raises(BadParameter):
            real_transport.publisher(text, messages.ILLUMINANCE, contract.SENSOR)
        with pytest.raises(BadParameter):
            real_transport.subscribe(text, messages.ILLUMINANCE, contract.SENSOR, print)
        return
    real_transport.publisher(full, messages.ILLUMINANCE, contract.SENSOR)
    real_transport.subscribe(full, messages.ILLUMINANCE, contract.SENSOR, lambda m: None)


def test_the_longest_name_carries_a_message_on_both_transports(real_transport, wait_until):
    longest = "/" + "a" * (names.MAX_TOPIC_LENGTH - 1)
    got = []
    real_transport.subscribe(longest, messages.ILLUMINANCE, contract.RELIABLE, got.append)
    pub = real_transport.publisher(longest, messages.ILLUMINANCE, contract.RELIABLE)
    assert wait_until(lambda: (pub.publish(messages.Light(1.0, 5.0, 0.0)), got)[1],
                      timeout=20, step=0.1)
    assert got[0].lux == 5.0
    with pytest.raises(BadParameter, match="too long"):
        real_transport.publisher(longest + "a", messages.ILLUMINANCE, contract.RELIABLE)


@pytest.mark.parametrize("kind", ["dds", "rclpy"])
@pytest.mark.parametrize("argv", [
    ["probe", "--drive", "create3:/" + "a" * 65536],
    ["probe", "--sensor", "ros:/" + "a" * 300],
    ["publish-light", "--sensor", "tsl2591:emulated=5", "--topic", "/" + "b" * 65536],
])
def test_a_huge_name_is_one_line_and_exit_2_never_a_crash(kind, argv):
    done = helpers.cli(*(argv + ["--transport", kind]), domain=helpers.domain_id(), timeout=60)
    assert done.returncode == 2, done.stderr[-500:]
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and len(lines[0]) < 400 and "too long" in lines[0], done.stderr[:500]
    assert sys.getsizeof(done.stderr) < 4000
