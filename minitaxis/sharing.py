"""Sharing between the robots of a team: what each robot sends, when, and how its controller uses it.

One seam, like the learner's variants (:mod:`minitaxis.variants`): a *mode*
says exactly what a robot sends, when it sends it and what its controller
does with what it receives; the same code runs in the simulator
(:mod:`sim.swarm`, over the simulated network :mod:`sim.comm`) and on robots
(``minitaxis run --share TOPIC``, over DDS: :mod:`hal.ros2.team`). ``none``
costs nothing: no message, no wrapper, the controller runs alone.

The team message
----------------

============ ====================================================================
field        meaning
============ ====================================================================
``robot``    the sender's id: a name of letters, digits and ``_`` (``robot_2``)
``seq``      the sender's sequence number, 0 at its first message, +1 each message
``best``     the best (largest) reading the sender has had so far
``q``        its Q-table, 8 numbers (``Q[s][a]`` at index ``2 s + a``), in the
             modes that merge tables; absent (None) otherwise
``stamp``    when it was sent, s (the simulator's clock, or the sender's system
             clock on robots)
============ ====================================================================

When: a robot sends one message after a decision when at least ``period_s``
has passed since its previous one (``period_s = 0``: after every decision),
and nothing in mode ``none``.

Modes, exactly
--------------

Every robot keeps ``own_best``, the largest reading it has consumed, and a
:class:`TeamView` of its peers: the newest valid message of each, dropped when
older than ``team_timeout_s``. ``team_best = max(own_best, best of every
peer in the view)``. At each decision, with ``y`` the reading:

================ ==================================================================
mode             what the controller does with it
================ ==================================================================
``none``         nothing is sent or received
``best-reading`` before the decision the learner's epsilon is the stay-explore rule
                 with the team's best in place of its own: ``e = epsilon_explore``
                 if ``y < team_best - (1 - stay_fraction) * |team_best|``
                 (:func:`minitaxis.variants.near_best`), else the epsilon its own
                 schedule gives (``epsilon``, the decayed ``e_k``, or its own
                 stay-explore value); the learner's ``epsilon_explore`` and
                 ``stay_fraction`` set the rule. Messages carry no Q-table
``q-average``    every ``merge_every`` decisions, after the decision, the learner's
                 Q-table becomes the mean of its own and every peer's latest table
                 in the view: ``Q[i] = (Q_own[i] + Q_1[i] + ... + Q_n[i]) / (n + 1)``,
                 summed left to right, own first, peers by id (AVE-Q); no peer
                 with a table: unchanged
``q-best``       the same schedule; ``Q[i] = max(Q_own[i], Q_1[i], ..., Q_n[i])``,
                 entry by entry (BEST-Q)
================ ==================================================================

AVE-Q and BEST-Q are the averaging and best-value merges compared by
Abed-alguni, Paul, Chalup and Henskens (2016, "A comparison study of
cooperative Q-learning algorithms for independent learners", IJAI 14(1));
sharing a best reading is glowworm swarm optimisation's broadcast of the
luciferin level (Krishnanand and Ghose 2009), reduced to one number. A
merged table is a mean or a maximum of finite tables within the learner's
bounds, so it is finite and within them too.

Bad messages
------------

:meth:`TeamView.receive` keeps a message only if every field is what the
table says (a finite ``best`` and ``stamp``, ``q`` None or exactly 8 finite
numbers with ``|q| <=`` :data:`minitaxis.params.Q_BOUND`, a well-formed id
that is not the receiver's own, and a known robot when the team was listed);
any other message is dropped and counted by its reason in
:attr:`TeamView.rejected`, never raised and never let near a Q-table.

Which controllers take which modes is their registry entry's ``sharing``
field (:mod:`minitaxis.controllers`); a controller taking ``best-reading``
has a settable ``team_best``, one taking the merges ``q_values()`` and
``load_q(values)`` (:class:`minitaxis.LearnerController` has all three).
Standard library only.
"""

import re

from minitaxis.errors import BadParameter
from minitaxis.learner import as_reading
from minitaxis.params import Q_BOUND
from minitaxis.setting import INTEGER, Setting, as_integer, as_number

NONE = "none"
BEST_READING = "best-reading"
Q_AVERAGE = "q-average"
Q_BEST = "q-best"
MODES = (NONE, BEST_READING, Q_AVERAGE, Q_BEST)
Q_SIZE = 8  # a Q-table: 4 states x 2 actions, flat
MAX_PEERS = 64  # the most peers a view holds (a flood of ids cannot grow it further)
MAX_SEQ = 2 ** 63 - 1
_ID = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}\Z")

# Why a message was dropped (the keys of TeamView.rejected).
REASONS = ("type", "robot", "unknown", "duplicate", "seq", "reading", "stamp", "q-table",
           "repeat", "full")

# The team's settings (the simulator's network adds its own: sim.comm.SETTINGS).
SETTINGS = (
    Setting("period_s", 0.0, 0.0, 3600.0, "s", "time between a robot's team messages (0: "
            "after every decision)"),
    Setting("merge_every", 10, 1, 10 ** 6, "decisions", "decisions between two Q-table "
            "merges (q-average, q-best)", kind=INTEGER),
    Setting("team_timeout_s", 10.0, 0.0, 86400.0, "s", "a peer not heard from for this "
            "long leaves the team view", low_open=True),
)
NAMES = tuple(s.name for s in SETTINGS)


def check_mode(mode):
    """``mode`` if it is one of :data:`MODES`, else ``BadParameter`` naming them."""
    if not isinstance(mode, str) or mode not in MODES:
        raise BadParameter("share=%r is invalid: expected one of %s" % (mode, ", ".join(MODES)))
    return mode


def check_team(mode, robots, names=("share", "robots")):
    """``mode`` (checked, :func:`check_mode`) unless it shares something (not ``none``) in a
    team of fewer than two robots, where there is no peer to share with: then
    ``BadParameter`` naming both. ``names``: how the message names the two (the CLI's
    ``--share``, ``--robots``)."""
    check_mode(mode)
    if isinstance(robots, bool) or not isinstance(robots, int) or robots < 1:
        raise BadParameter("%s%s%r is invalid: expected a whole number of robots >= 1"
                           % (names[1], " " if names[1].startswith("-") else "=", robots))
    if mode != NONE and robots < 2:
        sep = [" " if n.startswith("-") else "=" for n in names]
        raise BadParameter("%s%s%s needs at least 2 robots: %s%s%d has no peer to share with "
                           "(expected more robots, or %s%snone)"
                           % (names[0], sep[0], mode, names[1], sep[1], robots, names[0],
                              sep[0]))
    return mode


def check_robot_id(robot, what="robot id"):
    """``robot`` if it is a well-formed id (letters, digits, ``_``; not starting with a
    digit; at most 64 characters), else ``BadParameter``."""
    if not isinstance(robot, str) or not _ID.match(robot):
        raise BadParameter("%s %r is invalid: expected letters, digits and '_' (not starting "
                           "with a digit), at most 64 characters, e.g. robot_1" % (what, robot))
    return robot


def settings(given=None):
    """The team settings: defaults under ``given`` (checked; an unknown name is refused)."""
    given = dict(given or {})
    for key in given:
        if key not in NAMES:
            raise BadParameter("unknown team setting %r: expected one of %s"
                               % (key, ", ".join(NAMES)))
    return dict((s.name, s.check(given[s.name] if s.name in given else s.default))
                for s in SETTINGS)


class TeamMessage:
    """One team message (see the module docstring): ``TeamMessage(robot, seq, best, q,
    stamp)``; ``q`` None or a tuple of 8 floats. Built by :meth:`TeamController.message`;
    a received one is checked by :meth:`TeamView.receive`, not here."""

    __slots__ = ("robot", "seq", "best", "q", "stamp")

    def __init__(self, robot, seq, best, q, stamp):
        self.robot = robot
        self.seq = seq
        self.best = best
        self.q = q
        self.stamp = stamp

    def __eq__(self, other):
        return isinstance(other, TeamMessage) and all(
            getattr(self, k) == getattr(other, k) for k in self.__slots__)

    def __repr__(self):
        return "TeamMessage(%r, %r, %r, %r, %r)" % (self.robot, self.seq, self.best, self.q,
                                                     self.stamp)


def _finite(value):
    if type(value) is float:
        return value if value - value == 0.0 else None
    x = as_number(value)
    return x if x is not None and x - x == 0.0 else None


def message_problem(msg):
    """``(reason, detail)`` why ``msg`` is not a valid team message, or None (the reasons
    of :data:`REASONS`; ``unknown``, ``duplicate``, ``repeat`` and ``full`` depend on the
    receiver and are :class:`TeamView`'s)."""
    if not isinstance(msg, TeamMessage):
        return "type", "a %s, not a TeamMessage" % type(msg).__name__
    if not isinstance(msg.robot, str) or not _ID.match(msg.robot):
        return "robot", "robot id %r is malformed" % (msg.robot,)
    seq = as_integer(msg.seq)
    if seq is None or not 0 <= seq <= MAX_SEQ:
        return "seq", "seq %r is not an integer 0..2**63-1" % (msg.seq,)
    if _finite(msg.best) is None:
        return "reading", "best reading %r is not a finite number" % (msg.best,)
    if _finite(msg.stamp) is None:
        return "stamp", "stamp %r is not a finite number" % (msg.stamp,)
    q = msg.q
    if q is not None:
        if not isinstance(q, (list, tuple)) or len(q) != Q_SIZE:
            size = len(q) if isinstance(q, (list, tuple)) else type(q).__name__
            return "q-table", "Q-table of %s entries: expected %d" % (size, Q_SIZE)
        for v in q:
            x = _finite(v)
            if x is None or not -Q_BOUND <= x <= Q_BOUND:
                return "q-table", "Q-table entry %r is not a finite number within +-%g" % (
                    v, Q_BOUND)
    return None


class TeamView:
    """What one robot knows of its team: the newest valid message of each peer.

    ``TeamView(robot, timeout_s, team=None)``: ``robot`` the receiver's own id;
    ``timeout_s`` how long a peer's message counts (:meth:`expire`); ``team`` the ids of
    the robots that may send (None: any well-formed id, up to :data:`MAX_PEERS`).
    ``now`` is the receiver's clock (the simulator's, or this machine's monotonic clock).
    Counters: ``accepted``, ``rejected`` (reason -> count), ``notes`` (one line per
    kind of rejection, the first of each, for a log).
    """

    def __init__(self, robot, timeout_s, team=None):
        self.robot = check_robot_id(robot)
        self.timeout_s = float(timeout_s)
        self.team = None if team is None else frozenset(check_robot_id(r, "team id")
                                                        for r in team)
        self._peers = {}  # id -> (message, arrival time)
        self.accepted = 0
        self.rejected = dict((r, 0) for r in REASONS)
        self.notes = []

    def reject(self, reason, detail):
        """Count a message dropped for ``reason`` (one of :data:`REASONS`; ``detail`` names
        it, kept in :attr:`notes` the first time); False."""
        if not self.rejected[reason]:
            self.notes.append("team message dropped (%s): %s" % (reason, detail))
        self.rejected[reason] += 1
        return False

    def receive(self, msg, now, checked=False):
        """Keep ``msg`` (arrived at ``now``) if it is valid and newer than what the view
        holds of its sender; True when kept. Never raises on a bad message. ``checked``:
        ``msg`` passed :func:`message_problem` already and is kept as it is (the simulator
        checks each message once, not once per receiver)."""
        if not checked:
            problem = message_problem(msg)
            if problem is not None:
                return self.reject(*problem)
        if msg.robot == self.robot:
            return self.reject("duplicate", "another robot sends as %r, this robot's own id"
                                % (msg.robot,))
        if self.team is not None and msg.robot not in self.team:
            return self.reject("unknown", "robot %r is not one of the team %s"
                                % (msg.robot, ", ".join(sorted(self.team))))
        held = self._peers.get(msg.robot)
        if held is not None:
            old = held[0]
            if msg.seq == old.seq:
                return self.reject("repeat", "robot %r sent seq %d again" % (msg.robot,
                                                                              msg.seq))
            if msg.seq < old.seq and not float(msg.stamp) > float(old.stamp):
                return self.reject("repeat", "robot %r: seq %d after %d, not newer"
                                    % (msg.robot, msg.seq, old.seq))
        elif len(self._peers) >= MAX_PEERS:
            return self.reject("full", "the view holds %d robots already" % MAX_PEERS)
        if not checked:
            q = None if msg.q is None else tuple(float(v) for v in msg.q)
            msg = TeamMessage(msg.robot, int(msg.seq), float(msg.best), q, float(msg.stamp))
        self._peers[msg.robot] = (msg, float(now))
        self.accepted += 1
        return True

    def expire(self, now):
        """Drop every peer whose newest message arrived more than ``timeout_s`` before
        ``now``; the ids dropped, sorted."""
        gone = sorted(r for r, (_, at) in self._peers.items() if now - at > self.timeout_s)
        for r in gone:
            del self._peers[r]
        return gone

    def peers(self):
        """The ids the view holds, sorted."""
        return sorted(self._peers)

    def latest(self, robot):
        """The newest message of ``robot`` in the view, or None."""
        held = self._peers.get(robot)
        return None if held is None else held[0]

    def team_best(self, own_best):
        """``max(own_best, every peer's best)`` (``own_best`` None: the peers' alone, None
        when there are none either)."""
        best = own_best
        for msg, _ in self._peers.values():
            if best is None or msg.best > best:
                best = msg.best
        return best

    def q_tables(self):
        """The peers' Q-tables in the view, by id: a list of 8-tuples."""
        return [self._peers[r][0].q for r in sorted(self._peers)
                if self._peers[r][0].q is not None]


def q_average(own, tables):
    """AVE-Q: entry by entry the mean of ``own`` and ``tables``, summed left to right,
    own first (see the module docstring)."""
    n = len(tables) + 1
    out = []
    for i in range(Q_SIZE):
        total = own[i]
        for t in tables:
            total += t[i]
        out.append(total / n)
    return out


def q_best(own, tables):
    """BEST-Q: entry by entry the largest of ``own`` and ``tables``."""
    out = []
    for i in range(Q_SIZE):
        best = own[i]
        for t in tables:
            if t[i] > best:
                best = t[i]
        out.append(best)
    return out


class Mode:
    """One sharing mode: ``name``; ``uses_best`` (the team's best sets the controller's
    ``team_best`` before each decision); ``sends_q`` (messages carry the Q-table);
    ``merge`` the merge rule (None: no merging). :data:`BY_NAME` holds them."""

    __slots__ = ("name", "uses_best", "sends_q", "merge")

    def __init__(self, name, uses_best=False, merge=None):
        self.name = name
        self.uses_best = uses_best
        self.sends_q = merge is not None
        self.merge = merge

    def needs(self):
        """The attributes a controller must have to take this mode."""
        if self.uses_best:
            return ("team_best",)
        if self.merge is not None:
            return ("q_values", "load_q")
        return ()

    def __repr__(self):
        return "Mode(%r)" % (self.name,)


BY_NAME = {NONE: Mode(NONE), BEST_READING: Mode(BEST_READING, uses_best=True),
           Q_AVERAGE: Mode(Q_AVERAGE, merge=q_average), Q_BEST: Mode(Q_BEST, merge=q_best)}


def mode(name):
    """The :class:`Mode` called ``name`` (``BadParameter`` listing :data:`MODES`)."""
    return BY_NAME[check_mode(name)]


class TeamController:
    """A controller as one robot of a team: it takes the team's messages and makes its own.

    ``TeamController(controller, mode, view, merge_every=10, period_s=0.0)``: ``controller``
    any controller for :func:`minitaxis.run_loop` that has what ``mode`` needs
    (:meth:`Mode.needs`); ``view`` the robot's :class:`TeamView`, filled by the transport
    (the simulator's network, or DDS) between decisions. :meth:`act` is the controller's
    decision with the mode's rule around it (the module docstring); :meth:`due` and
    :meth:`message` make the robot's next message. Attributes beside the controller's own
    (``linear``, ``angular``, ``phase``, ``state``, ``action``, ``reward``, passed through):
    ``own_best``, ``team_best`` (the value of the last decision, for the log), ``decisions``,
    ``merges``, ``sent``.
    """

    def __init__(self, controller, mode_name, view, merge_every=10, period_s=0.0):
        self.mode = mode(mode_name)
        missing = [a for a in self.mode.needs() if not hasattr(controller, a)]
        if missing:
            raise BadParameter("share=%r needs a controller with %s: %s has not"
                               % (self.mode.name, ", ".join(missing), type(controller).__name__))
        self.controller = controller
        self.view = view
        self.merge_every = settings({"merge_every": merge_every})["merge_every"]
        self.period_s = settings({"period_s": period_s})["period_s"]
        self.own_best = None
        self.team_best = None
        self.decisions = 0
        self.merges = 0
        self.sent = 0
        self._last_sent = None

    @property
    def robot(self):
        """This robot's id (its view's)."""
        return self.view.robot

    def act(self, reading):
        """One decision: own best, the mode's rule, the controller's decision, a merge when
        one is due."""
        x = as_reading(reading)  # refused before anything changes
        if self.own_best is None or x > self.own_best:
            self.own_best = x
        best = self.view.team_best(self.own_best)
        self.team_best = best
        m = self.mode
        c = self.controller
        if m.uses_best:
            c.team_best = best
        c.act(x)
        self.decisions += 1
        if m.merge is not None and self.decisions % self.merge_every == 0:
            tables = self.view.q_tables()
            if tables:
                c.load_q(m.merge(c.q_values(), tables))
                self.merges += 1

    def due(self, now):
        """Whether a message is due at ``now`` (after this robot's first decision, then
        every ``period_s``)."""
        if self.mode.name == NONE or self.own_best is None:
            return False
        return self._last_sent is None or now - self._last_sent >= self.period_s - 1e-9

    def message(self, stamp, now=None):
        """This robot's next :class:`TeamMessage`, stamped ``stamp`` (its sequence number
        advances; ``now``, default ``stamp``, is the clock :meth:`due` measures on)."""
        q = tuple(self.controller.q_values()) if self.mode.sends_q else None
        msg = TeamMessage(self.view.robot, self.sent, self.own_best, q, stamp)
        self.sent += 1
        self._last_sent = stamp if now is None else now
        return msg

    # -- the wrapped controller's attributes -------------------------------------------------
    @property
    def linear(self):
        return self.controller.linear

    @property
    def angular(self):
        return self.controller.angular

    @property
    def phase(self):
        return self.controller.phase

    @property
    def state(self):
        return self.controller.state

    @property
    def action(self):
        return self.controller.action

    @property
    def reward(self):
        return self.controller.reward

    def notice_hazard(self, name):
        """Passed on to the controller when it listens for hazards."""
        notice = getattr(self.controller, "notice_hazard", None)
        if notice is not None:
            notice(name)

    def to_dict(self):
        """The wrapped controller's checkpoint state (the team's is not kept)."""
        return self.controller.to_dict()


# -- on the wire (DDS) ---------------------------------------------------------------------------
#
# The team message travels as a sensor_msgs/msg/JointState, a type every ROS 2 installation
# has, so rclpy carries it without a message package of minitaxis's own (a new package would
# need ROS's build tools). Its IDL, and where each field goes:
#
#     struct JointState {                    // sensor_msgs/msg/JointState
#         std_msgs::msg::Header header;      // stamp = stamp, frame_id = robot
#         sequence<string> name;             // [WIRE_MARKER, the sender's nonce]
#         sequence<double> position;         // [seq, best]
#         sequence<double> velocity;         // the Q-table, 8 values, or empty
#         sequence<double> effort;           // empty
#     };
#
# The nonce (NONCE_CHARS hex digits, new for each process) tells a robot its own messages,
# which DDS hands back to it, from another robot's that carry the same id (a duplicate).

WIRE_TYPE = "sensor_msgs/msg/JointState"
WIRE_MARKER = "minitaxis/team/1"
NONCE_CHARS = 8
MAX_EXACT_SEQ = 2 ** 53  # a sequence number a double holds exactly


def to_wire(msg, nonce):
    """The JointState fields of ``msg``: ``(stamp, frame_id, name, position, velocity,
    effort)``."""
    q = [] if msg.q is None else [float(v) for v in msg.q]
    return (float(msg.stamp), msg.robot, [WIRE_MARKER, nonce],
            [float(msg.seq), float(msg.best)], q, [])


def from_wire(stamp, frame_id, name, position, velocity, effort):
    """``(message, nonce)`` from JointState fields, or ``(None, (reason, detail))`` when they
    are not a team message (reason ``"type"``) or hold a bad sequence number (``"seq"``;
    the other fields are :meth:`TeamView.receive`'s to check)."""
    name = list(name)
    if len(name) != 2 or name[0] != WIRE_MARKER or len(position) != 2 or len(effort):
        return None, ("type", "a JointState that is not a %s team message (name %r)"
                      % (WIRE_MARKER, name[:2]))
    seq = position[0]
    if not (seq - seq == 0.0 and 0.0 <= seq <= MAX_EXACT_SEQ and seq == int(seq)):
        return None, ("seq", "seq %r is not an integer 0..2**53" % (seq,))
    q = None if not len(velocity) else tuple(velocity)
    return TeamMessage(frame_id, int(seq), position[1], q, stamp), name[1]


def _align(offset, size):
    return (offset + size - 1) // size * size


def wire_size(msg, nonce_chars=NONCE_CHARS):
    """The bytes of ``msg`` on the wire: its JointState in XCDR1, the 4-byte encapsulation
    header included (what the simulator counts as a message's cost)."""
    off = 8  # header.stamp: int32 sec, uint32 nanosec
    strings = [[msg.robot], [WIRE_MARKER, "0" * nonce_chars]]
    off = _align(off, 4) + 4 + len(msg.robot.encode("utf-8")) + 1  # header.frame_id
    off = _align(off, 4) + 4  # name: its count
    for s in strings[1]:
        off = _align(off, 4) + 4 + len(s.encode("utf-8")) + 1
    for count in (2, 0 if msg.q is None else len(msg.q), 0):  # position, velocity, effort
        off = _align(off, 4) + 4
        if count:
            off = _align(off, 8) + 8 * count
    return 4 + _align(off, 4)
