"""ROS 2 names: namespaces, topic names, their DDS topic names, the domain id.

The one check of every name before any middleware sees it, on both transports
(``rclpy`` and ``dds``), following the rules rmw applies
(``rmw_validate_full_topic_name``, ``rmw_validate_namespace``):

======================== ==================================================
rule                     example refused
======================== ==================================================
tokens of ASCII letters, ``/robot-1``, ``/ä``, ``/a b``
digits and ``_``
no token starts with a   ``/1robot``
digit
no empty token           ``/a//b`` (a trailing ``/`` is dropped, as a
                         namespace's)
at most 247 characters   a topic of 248 (rmw: 255 - 8, room for DDS'
fully qualified          ``rt`` prefix and suffixes)
at most 245 characters   a namespace of 246 (rmw's namespace limit)
domain id 0..232         233 (its RTPS ports would not fit in 16 bits)
======================== ==================================================

A ROS 2 topic ``/robot_1/cmd_vel`` is the DDS topic ``rt/robot_1/cmd_vel``
(rmw's "rt" prefix for ROS topics). The domain id comes from
``ROS_DOMAIN_ID``, as in ROS 2, unless given. Every refusal is one
:class:`~minitaxis.errors.BadParameter` line with the value cut to a
readable length (a 65,536-character name is not echoed whole).
"""

import os
import re

from minitaxis.errors import BadParameter

DOMAIN_ID_ENV = "ROS_DOMAIN_ID"
MAX_DOMAIN_ID = 232  # the largest id whose RTPS ports fit in 16 bits (DDSI-RTPS 9.6.1.1)
MAX_TOPIC_LENGTH = 247
"""The longest fully qualified topic name, characters (rmw's ``RMW_TOPIC_MAX_NAME_LENGTH``,
255 - 8)."""
MAX_NAMESPACE_LENGTH = 245
"""The longest namespace, characters (rmw's ``RMW_NAMESPACE_MAX_LENGTH``)."""
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_SHOWN = 60  # characters of a refused value shown in a message


def shown(value) -> str:
    """``repr(value)`` cut to a readable length, saying how long it was."""
    text = repr(value)
    if len(text) <= _SHOWN:
        return text
    size = len(value) if isinstance(value, str) else len(text)
    return "%s...(%d characters)" % (text[:_SHOWN], size)


def _tokens(text, what):
    if not isinstance(text, str):
        raise BadParameter("%s %s is not a string" % (what, shown(text)))
    limit = MAX_NAMESPACE_LENGTH if what == "namespace" else MAX_TOPIC_LENGTH
    if len(text) > limit + 2:  # before any work on it: a leading and a trailing "/" at most
        raise BadParameter("%s %s is too long: expected at most %d characters (the ROS 2 "
                           "limit)" % (what, shown(text), limit))
    # a namespace may be written "robot_1" or "/robot_1/"; a topic is one "/" at most, then
    # tokens (rmw refuses "//a" and "a/")
    stripped = text.strip("/") if what == "namespace" else text[1:] if text[:1] == "/" else text
    if not stripped:
        return []
    tokens = stripped.split("/")
    for token in tokens:
        if not _TOKEN.match(token):
            raise BadParameter("%s %s is not a ROS 2 name: expected tokens of letters, digits "
                               "and '_' (not starting with a digit) separated by single '/', "
                               "e.g. '/robot_1'" % (what, shown(text)))
    return tokens


def _bounded(name, what, original, limit):
    if len(name) > limit:
        raise BadParameter("%s %s is too long: %d characters, expected at most %d (the ROS 2 "
                           "limit)" % (what, shown(original), len(name), limit))
    return name


def namespace(text: str) -> str:
    """``"robot_1"``, ``"/robot_1/"`` -> ``"/robot_1"``; ``""`` or ``"/"`` -> ``""``."""
    tokens = _tokens(text or "", "namespace")
    return _bounded("/" + "/".join(tokens) if tokens else "", "namespace", text,
                    MAX_NAMESPACE_LENGTH)


def topic(text: str, ns: str = "") -> str:
    """A fully qualified topic: ``topic("cmd_vel", "/robot_1")`` -> ``"/robot_1/cmd_vel"``.

    An absolute ``text`` (leading ``/``) ignores ``ns``, as in ROS 2. A trailing
    ``/`` is refused, as rmw refuses it.
    """
    tokens = _tokens(text, "topic")
    if not tokens:
        raise BadParameter("topic %s is empty: expected a name such as '/light'" % (shown(text),))
    if text.startswith("/"):
        full = "/" + "/".join(tokens)
    else:
        full = namespace(ns) + "/" + "/".join(tokens)
    return _bounded(full, "topic", text if text.startswith("/") or not ns else full,
                    MAX_TOPIC_LENGTH)


def dds_topic(ros_topic: str) -> str:
    """The DDS topic name of a fully qualified ROS 2 topic: ``/odom`` -> ``rt/odom``."""
    return "rt" + topic(ros_topic)


def domain_id(value: int | str | None = None, environ: dict | None = None) -> int:
    """The ROS 2 domain id: ``value`` if given, else ``$ROS_DOMAIN_ID``, else 0."""
    source = "domain id"
    if value is None:
        environ = os.environ if environ is None else environ
        value = environ.get(DOMAIN_ID_ENV, "").strip()
        source = DOMAIN_ID_ENV
        if not value:
            return 0
    number = None
    if not isinstance(value, bool) and (not isinstance(value, str) or len(value) <= 20):
        try:
            number = int(value)
            if number != float(value):
                number = None
        except (TypeError, ValueError, OverflowError):
            number = None
    if number is None or not 0 <= number <= MAX_DOMAIN_ID:
        raise BadParameter("%s=%s is invalid: expected an integer 0..%d (the robot's "
                           "ROS_DOMAIN_ID)" % (source, shown(value), MAX_DOMAIN_ID))
    return number
