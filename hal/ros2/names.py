"""ROS 2 names: namespaces, topic names, their DDS topic names, the domain id.

A ROS 2 topic ``/robot_1/cmd_vel`` is the DDS topic ``rt/robot_1/cmd_vel``
(rmw's "rt" prefix for ROS topics). A name is made of tokens of letters,
digits and underscores, not starting with a digit, joined by ``/``.
The domain id comes from ``ROS_DOMAIN_ID``, as in ROS 2, unless given.
"""

import os
import re

from minitaxis.errors import BadParameter

DOMAIN_ID_ENV = "ROS_DOMAIN_ID"
MAX_DOMAIN_ID = 232  # the largest id whose RTPS ports fit in 16 bits (DDSI-RTPS 9.6.1.1)
_TOKEN = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


def _tokens(text, what):
    if not isinstance(text, str):
        raise BadParameter("%s %r is not a string" % (what, text))
    stripped = text.strip("/")
    if not stripped:
        return []
    tokens = stripped.split("/")
    for token in tokens:
        if not _TOKEN.match(token):
            raise BadParameter("%s %r is not a ROS 2 name: expected tokens of letters, digits "
                               "and '_' (not starting with a digit) separated by '/', "
                               "e.g. '/robot_1'" % (what, text))
    return tokens


def namespace(text: str) -> str:
    """``"robot_1"``, ``"/robot_1/"`` -> ``"/robot_1"``; ``""`` or ``"/"`` -> ``""``."""
    tokens = _tokens(text or "", "namespace")
    return "/" + "/".join(tokens) if tokens else ""


def topic(text: str, ns: str = "") -> str:
    """A fully qualified topic: ``topic("cmd_vel", "/robot_1")`` -> ``"/robot_1/cmd_vel"``.

    An absolute ``text`` (leading ``/``) ignores ``ns``, as in ROS 2.
    """
    tokens = _tokens(text, "topic")
    if not tokens:
        raise BadParameter("topic %r is empty: expected a name such as '/light'" % (text,))
    if text.startswith("/"):
        return "/" + "/".join(tokens)
    return namespace(ns) + "/" + "/".join(tokens)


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
    try:
        number = int(value)
    except (TypeError, ValueError):
        number = None
    if isinstance(value, bool) or number is None or not 0 <= number <= MAX_DOMAIN_ID \
            or number != float(value):
        raise BadParameter("%s=%r is invalid: expected an integer 0..%d (the robot's "
                           "ROS_DOMAIN_ID)" % (source, value, MAX_DOMAIN_ID))
    return number
