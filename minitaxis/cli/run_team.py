"""``minitaxis run --share TOPIC``: this robot as one of a team that shares what it senses.

Options (checked with the others, before anything opens; a bad one is one line,
exit status 2):

==================== =================================================================
option               meaning
==================== =================================================================
``--share TOPIC``    publish and subscribe the team message on this ROS 2 topic
                     (:mod:`hal.ros2.team`; reliable, transient-local, depth 1)
``--share-mode M``   best-reading (default), q-average or q-best
                     (:mod:`minitaxis.sharing`)
``--robot-id ID``    this robot's id in the team (default: the last name of the
                     drive's namespace, ``create3:/robot_2`` -> ``robot_2``)
``--team IDS``       the ids that may send, comma-separated (default: any); a message
                     from another id is dropped and counted
``--team-timeout S`` a peer silent this long is dropped from the team (default 10)
``--share-period S`` seconds between this robot's messages (default 0: every decision)
``--merge-every K``  decisions between Q-table merges (q-average, q-best; default 10)
==================== =================================================================

The run's log gains the column ``team_best``. ``--resume`` does not take
``--share``: what the team sent while the run was down cannot be replayed.
"""

from minitaxis.errors import BadParameter, UsageError

SHARE_MODES = ("best-reading", "q-average", "q-best")  # minitaxis.sharing.MODES less none


def add_options(parser):
    """The team's options of ``run``."""
    g = parser.add_argument_group("team (several robots sharing over ROS 2)")
    g.add_argument("--share", metavar="TOPIC",
                   help="publish and subscribe the team message on TOPIC (e.g. /team); the "
                        "log gains team_best")
    g.add_argument("--share-mode", metavar="MODE", default="best-reading",
                   help="what is shared: best-reading (default), q-average, q-best")
    g.add_argument("--robot-id", metavar="ID",
                   help="this robot's id (default: the drive's namespace, create3:/robot_2 "
                        "-> robot_2)")
    g.add_argument("--team", metavar="ID,ID,...",
                   help="the robots that may send (default: any)")
    g.add_argument("--team-timeout", metavar="S", default="10",
                   help="drop a peer silent this long, s (default 10)")
    g.add_argument("--share-period", metavar="S", default="0",
                   help="seconds between this robot's messages (default 0: every decision)")
    g.add_argument("--merge-every", metavar="K", default="10",
                   help="decisions between Q-table merges (default 10)")


def plan(args):
    """The team's settings from the options, or None without ``--share``; UsageError on a
    bad one."""
    if not getattr(args, "share", None):
        return None
    from minitaxis import sharing
    from minitaxis.cli.options import int_option, parse_value

    if args.share_mode not in SHARE_MODES:
        raise UsageError("--share-mode %r is unknown: expected one of %s"
                         % (args.share_mode, ", ".join(SHARE_MODES)))
    if getattr(args, "resume", False):
        raise UsageError("--resume does not take --share: what the team sent while the run "
                         "was down cannot be replayed")
    robot = args.robot_id or _robot_from_drive(args.drive)
    team = None
    try:
        from hal.ros2 import names

        topic = names.topic(args.share)
        sharing.check_robot_id(robot, "--robot-id")
        if args.team:
            team = [t.strip() for t in args.team.split(",")]
            for t in team:
                sharing.check_robot_id(t, "--team id")
            if len(set(team)) != len(team):
                raise BadParameter("--team %r names a robot twice: expected each id once"
                                   % (args.team,))
            if robot not in team:
                raise BadParameter("--team %r does not name this robot, %r" % (args.team, robot))
        settings = sharing.settings({
            "team_timeout_s": parse_value(str(args.team_timeout)),
            "period_s": parse_value(str(args.share_period)),
            "merge_every": int_option("--merge-every", args.merge_every, 1)})
    except BadParameter as e:
        raise UsageError("--share: %s" % e)
    except ImportError as e:
        raise UsageError("--share needs the ROS 2 adapter: %s" % e)
    return {"topic": topic, "mode": args.share_mode, "robot": robot, "team": team,
            "settings": settings}


def _robot_from_drive(drive):
    """The last name of the drive's namespace (``create3:/robot_2`` -> ``robot_2``)."""
    name, _, ns = (drive or "").partition(":")
    last = ns.strip().strip("/").split("/")[-1] if ns.strip() else ""
    if not last:
        raise UsageError("--share needs --robot-id ID (the drive %r has no namespace to take "
                         "it from)" % (drive,))
    return last


def attach(args, team, controller, stack, err):
    """This robot's :class:`hal.ros2.team.TeamLink` (closed with ``stack``) and the
    controller the loop drives; ``(controller, link)``, the controller unchanged without
    ``--share``."""
    if team is None:
        return controller, None
    from hal.specs import ros2_plugin

    ros2_plugin("--share")
    from hal.ros2 import session
    from hal.ros2.team import TeamLink

    transport = session.usage(session.transport_for, args)
    stack.callback(transport.close)
    try:
        link = TeamLink(transport, team["topic"], team["robot"], team["mode"], team["settings"],
                        team["team"], err)
    except BadParameter as e:
        raise UsageError("--share: %s" % e)
    stack.callback(lambda: print("minitaxis run: team: %s" % link.summary(), file=err,
                                 flush=True))
    print("minitaxis run: team: %s as %s on %s (%s)" % (team["mode"], team["robot"],
                                                          link.topic, transport.describe()),
          file=err, flush=True)
    return link.wrap(controller), link
