"""``minitaxis twin``: the simulator served as a Create-3-like ROS 2 endpoint.

::

    minitaxis twin [--scenario NAME | --room FILE.toml] [--start N | --pose X,Y,DEG]
                   [--namespace NS]
                   [--domain-id N] [--transport auto|dds|rclpy] [--duration S]
                   [--light-topic TOPIC] [--pair-topics LEFT,RIGHT]
                   [--arena none|XMIN,YMIN,XMAX,YMAX]
                   [--config FILE.toml] [--param NAME=VALUE] [--seed N] [--record FILE.csv]

It subscribes ``cmd_vel`` and publishes ``odom``, ``hazard_detection`` and
``battery_state`` under the namespace, and the scenario's reading on
``--light-topic`` (default ``/light``), so that
``minitaxis run --drive create3[:NS] --sensor ros:/light`` runs the real
adapter against it; with ``--pair-topics /light/left,/light/right`` it also
publishes two sensors left and right of the heading, for a controller that
reads two (``run --controller braitenberg --sensor ros:/light/left --sensor
ros:/light/right``). It takes the settings file of every command
(``--config``, e.g. what ``tune --out`` wrote): it uses the scenario settings
of its scenario and names the others in one line
(:mod:`minitaxis.cli.settings_use`). See :mod:`hal.ros2.twin`. When it stops it says so in a
last line on stderr (how it ended, seconds served, commands, watchdog stops,
bumps) and prints a JSON summary on stdout. Ctrl-C or SIGTERM stops it within
a second, also while it is still starting (it checks between the steps of its
start and serves no tick after the signal); exit status 0 (duration over), 130 (Ctrl-C), 143 (SIGTERM), 1 (middleware
failure, or ``--record`` could not be written to the end), 2 (usage, or the middleware's package is missing: cyclonedds, or
rclpy without a sourced ROS 2).
"""

import sys

from minitaxis.cli.options import (add_room_option, add_setting_options, dumps, gather_settings,
                                   seconds_option)
from minitaxis.errors import UsageError
from minitaxis.cli.signals import StopOnSignal

DEFAULT_SCENARIO = "angled-lamp"  # the lab: a walled arena, so bumps happen as on the robot
EPILOG = ("exit status: 0 duration over; 1 middleware failure or a --record write failed; 2 usage error or an optional "
          "package missing (the message names it); 130 Ctrl-C; 143 SIGTERM")


def register(subparsers):
    """Add ``twin`` to the subcommands."""
    p = subparsers.add_parser(
        "twin", help="serve the simulator as a Create-3-like ROS 2 endpoint (digital twin)",
        description="A digital twin of the Create 3: subscribes cmd_vel, integrates the "
                    "scenario's world in real time (clipping, 0.5 s watchdog, walls with a "
                    "bump reflex), publishes odom, hazard_detection, battery_state and the "
                    "simulated light reading as sensor_msgs/Illuminance.",
        epilog=EPILOG)
    p.add_argument("--scenario", default=DEFAULT_SCENARIO, metavar="NAME",
                   help="scenario (default %(default)s); see `minitaxis sim --help`")
    add_room_option(p, repeatable=False)
    where = p.add_mutually_exclusive_group()
    where.add_argument("--start", type=int, default=1, metavar="N",
                       help="start N (1-based) of the scenario (default 1)")
    where.add_argument("--pose", metavar="X,Y,DEG", help="start pose instead of --start")
    p.add_argument("--arena", metavar="none|XMIN,YMIN,XMAX,YMAX",
                   help="walls (default: the scenario's; angled-lamp has a 6 m x 6 m arena)")
    p.add_argument("--namespace", default="", metavar="NS",
                   help="robot namespace, e.g. /robot_1 (default: none)")
    p.add_argument("--light-topic", default="/light", metavar="TOPIC",
                   help="where the reading is published (default %(default)s)")
    p.add_argument("--pair-topics", metavar="LEFT,RIGHT",
                   help="also publish two sensors, 0.14 m out at +-45 deg left and right of "
                        "the heading, on these two topics (for a controller that reads two: "
                        "run --sensor ros:LEFT --sensor ros:RIGHT)")
    p.add_argument("--duration", type=float, metavar="S", help="seconds to serve (default: "
                                                               "until Ctrl-C)")
    p.add_argument("--seed", type=int, default=0,
                   help="seed of the field's and sensor's noise, and of a room's random start "
                        "(default 0)")
    p.add_argument("--record", metavar="FILE.csv",
                   help="write every event (commands, watchdog stops, bumps) to FILE.csv")
    add_setting_options(p, 'scenario')
    from hal.ros2 import plugin

    plugin.add_arguments(p, sensor=False, drive=False, hazards=True)
    p.set_defaults(func=handle)


def _numbers(text, count, what):
    try:
        numbers = [float(part) for part in text.split(",")]
    except ValueError:
        numbers = []
    if len(numbers) != count or any(n != n or n in (float("inf"), float("-inf"))
                                    for n in numbers):
        raise UsageError("%s %r is malformed: expected %d comma-separated numbers"
                         % (what, text, count))
    return numbers


def build(args):
    """``(scenario, pose, arena)`` from the options; UsageError on bad ones."""
    from minitaxis.errors import BadParameter
    from sim import rooms, scenarios
    from minitaxis.cli import settings_use
    from minitaxis.cli.options import load_rooms

    room = None
    if args.room:
        name, (path, room) = next(iter(load_rooms([args.room]).items()))
        names = rooms.setting_names(room)
    elif args.scenario not in scenarios.NAMES:
        raise UsageError("unknown scenario %r: expected one of %s"
                         % (args.scenario, ", ".join(scenarios.NAMES)))
    else:
        names = scenarios.setting_names(args.scenario)
    plain, own = settings_use.sort(gather_settings(args))
    mine = dict((k, v) for k, v in plain["scenario"].items() if k in names)
    settings_use.note("twin", settings_use.controller_clauses("the twin", plain, own) + [
        settings_use.clause("settings of other scenarios", "theirs",
                            name if room is not None else args.scenario,
                            [k for k in plain["scenario"] if k not in names])])
    try:
        if room is not None:
            scen = scenarios.scenario(name, room=path, **mine)
        else:
            scen = scenarios.scenario(args.scenario, **mine)
        if args.pose:
            pose = tuple(_numbers(args.pose, 3, "--pose"))
        elif not 1 <= args.start <= len(scen.starts):
            raise UsageError("--start %d is invalid: %s has starts 1..%d"
                             % (args.start, scen.name, len(scen.starts)))
        else:
            pose = scen.start(args.start - 1, args.seed)
    except BadParameter as e:
        raise UsageError(str(e))
    arena = "scenario"
    if args.arena:
        arena = None if args.arena.strip().lower() == "none" else \
            tuple(_numbers(args.arena, 4, "--arena"))
    return scen, pose, arena


def _serve(args, domain, hazards, scen, pose, arena, record):
    """``(transport, twin)`` opened; the transport auto chose and a hazard topic it cannot
    carry are said on stderr. A DriveError (the transport's package missing, ...) closes
    what was opened."""
    from minitaxis.errors import BadParameter
    from hal.ros2 import contract, messages, transport
    from hal.ros2.twin import Twin

    required = tuple(k for k in messages.KINDS
                     if k != messages.HAZARDS or hazards == contract.HAZARDS_REQUIRED)
    tr = transport.open_transport(args.transport, domain, messages.KINDS, required)
    try:
        chosen = transport.choice_line(tr)
        if chosen:
            print("minitaxis twin: %s" % chosen, file=sys.stderr, flush=True)
        twin = Twin(tr, scen, pose, namespace=args.namespace, light_topic=args.light_topic,
                    seed=args.seed, arena=arena, record=record, hazards=hazards,
                    pair_topics=_pair_topics(args.pair_topics))
    except BadParameter as e:
        tr.close()
        raise UsageError(str(e))
    except BaseException:
        tr.close()
        raise
    if twin.hazards_missing:
        print("minitaxis twin: %s" % twin.hazards_missing, file=sys.stderr, flush=True)
    return tr, twin


def _pair_topics(text):
    """``--pair-topics LEFT,RIGHT`` as ``(left, right)``, or None."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2 or not all(parts):
        raise UsageError("--pair-topics %r is malformed: expected LEFT,RIGHT (two topics, e.g. "
                         "/light/left,/light/right)" % (text,))
    return tuple(parts)


def _final_line(signals, state, duration):
    """The last line on stderr: how the twin stopped and what it served."""
    from minitaxis.cli.signals import REASON

    how = ("stopped: %s" % REASON[signals.received] if signals.received is not None
           else "done: --duration %g s over" % duration)
    counts = ", ".join("%d %s%s" % (state[key], word, "" if state[key] == 1 or not plural
                                     else plural)
                       for key, word, plural in (("commands", "command", "s"),
                                                 ("ignored", "ignored", ""),
                                                 ("watchdog_stops", "watchdog stop", "s"),
                                                 ("bumps", "bump", "s")))
    return "minitaxis twin: %s after %.1f s serving: %s" % (how, state["t"], counts)


def handle(args):
    """Serve the twin; returns the exit status."""
    signals = StopOnSignal().install()  # first: a signal while starting stops it too
    try:
        return _handle(args, signals)
    finally:
        signals.restore()


def _handle(args, signals):
    from minitaxis.errors import BadParameter, DriveError
    from hal.optional_packages import EXIT_STATUS as EXIT_MISSING, PackageMissing
    from hal.ros2 import names, session

    scen, pose, arena = build(args)
    try:
        names.namespace(args.namespace)
        names.topic(args.light_topic)
        domain = names.domain_id(args.domain_id)
        hazards = session.hazards(args)
    except BadParameter as e:
        raise UsageError(str(e))
    _pair_topics(args.pair_topics)  # malformed: refused before anything opens
    args.duration = seconds_option("--duration", args.duration)  # finite, > 0
    record = None
    held = None
    if args.record:  # appended, locked on its inode, never over another file's content
        from minitaxis import outputs

        held = outputs.Outputs()
        out = held.add("--record", args.record, outputs.LOG)
        try:
            held.open()
        except BadParameter as e:
            raise UsageError(str(e))
        record = out.file
    stop = signals.event
    try:
        if stop.is_set():  # stopped while starting: nothing is served
            print(_final_line(signals, {"t": 0.0, "commands": 0, "ignored": 0,
                                        "watchdog_stops": 0, "bumps": 0}, args.duration),
                  file=sys.stderr, flush=True)
            return signals.status
        try:
            tr, twin = _serve(args, domain, hazards, scen, pose, arena, record)
        except DriveError as e:
            print("minitaxis twin: %s" % e, file=sys.stderr)
            return EXIT_MISSING if isinstance(e, PackageMissing) else 1
        try:
            print("minitaxis twin: %s from (%g, %g, %g deg), arena %s; cmd_vel on %s, odom on "
                  "%s, light on %s%s; %s; %s" % (
                      scen.name, pose[0], pose[1], pose[2],
                      "none" if twin.world.arena is None else list(twin.world.arena),
                      twin.topics["cmd_vel"], twin.topics["odom"], twin.topics["light"],
                      " (left %s, right %s)" % (twin.topics["left"], twin.topics["right"])
                      if "left" in twin.topics else "",
                      tr.describe(),
                      "for %g s" % args.duration if args.duration else "Ctrl-C to stop"),
                  file=sys.stderr, flush=True)
            twin.run(duration=args.duration, stop=stop)
            state = twin.state()
        finally:
            tr.close()
    finally:
        if held is not None:
            try:
                held.close()
            except OSError:
                pass  # the failed write is kept in twin.record_error (a failed open returned)
    print(dumps({"scenario": scen.name, "start": list(pose), "final": {
        "x": state["x"], "y": state["y"], "heading_rad": state["heading"]},
        "seconds": state["t"], "commands": state["commands"], "ignored": state["ignored"],
        "watchdog_stops": state["watchdog_stops"], "bumps": state["bumps"]}), flush=True)
    print(_final_line(signals, state, args.duration), file=sys.stderr, flush=True)
    if twin.record_error is not None:
        print("minitaxis twin: error: cannot write --record %r: %s; the record stops there"
              % (args.record, twin.record_error.strerror or twin.record_error), file=sys.stderr)
        return signals.status or 1
    return signals.status
