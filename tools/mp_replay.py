"""Replay recorded cases through the core; runs unchanged under CPython and MicroPython.

``micropython tools/mp_replay.py LIBDIR CASES.jsonl`` (or the same with
``python``) puts ``LIBDIR`` first on ``sys.path``, imports ``minitaxis`` from
there, runs every case (one JSON object a line) and prints one text line per
event. Run on both interpreters with the same cases, the two outputs must be
identical, line for line (``tests/test_micropython.py``).

Every float crosses the process boundary as the 16 hex digits of its IEEE-754
bits (``0.1`` is ``"f9a9999999999b93f"``, see :func:`enc`), never as decimal
text: MicroPython's ``repr`` and ``%.17g`` may print the same double
differently from CPython. Values in cases:

* ``"f<16 hex>"`` a float from its little-endian bits; ``"nan"``, ``"inf"``,
  ``"-inf"``; ``"s:<text>"`` a string; ``{"list": [...]}`` a list; JSON ints,
  booleans and ``null`` as themselves.

Case kinds: ``learner`` (readings and a recorded uniform stream through
``Learner.step``, bad readings included), ``motion`` (phases through
``Motion.command``), ``loop`` (``run_loop`` with ``LearnerController`` and
in-memory ports: sensor, drive, clock, hazards), ``errors`` (bad parameters
and arguments), ``clock`` (``ports.MonotonicClock``), ``int`` (readings
through ``IntLearner.step`` with ``XorShift32(seed).next24``, or a recorded
stream of ints, then a ``to_dict``/``from_dict`` round trip), ``intrt``
(readings through ``IntRunTumble.act`` with ``IntMotion`` on
``XorShift32(seed).next24`` or recorded draws, then the round trip) and
``ticks`` (``ports.TicksClock`` on a fake wrapping ticks source).
"""

import binascii
import json
import struct
import sys


def enc(v):
    """A value as an interpreter-independent token."""
    if isinstance(v, bool) or v is None:
        return repr(v)
    if isinstance(v, float):
        return "f" + binascii.hexlify(struct.pack("<d", v)).decode()
    if isinstance(v, int):
        return "%d" % v
    if isinstance(v, str):
        return "s:" + v
    if isinstance(v, (list, tuple)):
        return "[" + ",".join(enc(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ",".join("%s=%s" % (k, enc(v[k])) for k in sorted(v)) + "}"
    return "?" + type(v).__name__


def dec(v):
    """The value a case token stands for (see the module docstring)."""
    if isinstance(v, str):
        if v[:1] == "f" and len(v) == 17:
            return struct.unpack("<d", binascii.unhexlify(v[1:]))[0]
        if v in ("nan", "inf", "-inf"):
            return float(v)
        if v[:2] == "s:":
            return v[2:]
        raise ValueError("bad token %r" % v)
    if isinstance(v, dict):
        if "list" in v:
            return [dec(x) for x in v["list"]]
        return dict((k, dec(v[k])) for k in v)
    if isinstance(v, list):
        return [dec(x) for x in v]
    return v


class Replay:
    """A recorded random stream as the zero-argument callable the core expects."""

    def __init__(self, values):
        self.values = values
        self.i = 0

    def __call__(self):
        i = self.i
        if i >= len(self.values):
            raise IndexError("recorded stream exhausted after %d draws" % i)
        self.i = i + 1
        return self.values[i]


def own_message(e):
    """The message of ``e`` without the text it quotes from the interpreter's own
    exceptions (``KeyError``, ``TypeError``...), whose wording differs between
    CPython and MicroPython."""
    text = str(e)
    cut = text.find("malformed: ")
    return text if cut < 0 else text[:cut + 11] + "<the interpreter's message>"


def error_line(what, e, message=True):
    return "%s raised %s valueerror=%s oserror=%s msg=%s" % (
        what, type(e).__name__, isinstance(e, ValueError), isinstance(e, OSError),
        own_message(e) if message else "-")


def learner_line(k, learner):
    return "step %d phase=%d state=%d action=%d reward=%s memory=%s steps=%d prev=%s q=%s" % (
        k, learner.phase, learner.state, learner.action, enc(learner.reward),
        enc(learner.memory), learner.steps, enc(learner.previous_reading), enc(learner.q))


def run_learner(case, out):
    from minitaxis import Learner, Params

    rng = Replay(dec(case["uniforms"]))
    learner = Learner(Params(**dec(case["params"])), rng=rng)
    out("params " + enc(learner.params.to_dict()))
    for k, token in enumerate(case["readings"]):
        reading = dec(token)
        # snapshot before any reading that might be rejected (all but float tokens)
        before = None if isinstance(token, str) and token[:1] == "f" else enc(learner.to_dict())
        draws = rng.i
        try:
            phase = learner.step(reading)
        except ValueError as e:
            out(error_line("step %d" % k, e, case.get("messages", True)))
            out("unchanged=%s draws_unchanged=%s" % (
                before is not None and enc(learner.to_dict()) == before, rng.i == draws))
            continue
        if phase != learner.phase:
            out("step %d returned %r but phase is %r" % (k, phase, learner.phase))
        out(learner_line(k, learner))
    state = learner.to_dict()
    restored = Learner.from_dict(json.loads(json.dumps(state)), rng=rng)
    out("state " + enc(state))
    out("restored_equal=%s draws=%d" % (enc(restored.to_dict()) == enc(state), rng.i))


def run_motion(case, out):
    from minitaxis import Motion

    motion = Motion(rng=Replay(dec(case["uniforms"])), **dec(case["settings"]))
    out("motion " + enc(motion.to_dict()))
    for k, phase in enumerate(case["phases"]):
        motion.command(phase)
        out("command %d phase=%d linear=%s angular=%s" % (k, phase, enc(motion.linear),
                                                         enc(motion.angular)))


class ListSensor:
    """In-memory sensor: recorded readings in order; ``SensorError`` at read ``fail_at``."""

    def __init__(self, readings, fail_at):
        self.readings = readings
        self.fail_at = fail_at
        self.reads = 0

    def read(self):
        k = self.reads
        self.reads = k + 1
        if k == self.fail_at:
            from minitaxis.errors import SensorError

            raise SensorError("sensor gave up at read %d" % k)
        return self.readings[k]


class ScheduleHazards:
    """In-memory hazards port: names a bump at the listed polls."""

    def __init__(self, bumps):
        self.bumps = bumps
        self.polls = 0

    def hazard(self):
        k = self.polls
        self.polls = k + 1
        return "bump" if k in self.bumps else None


def run_loop_case(case, out):
    from minitaxis import Learner, LearnerController, Motion, Params, run_loop
    from minitaxis.ports import ManualClock, NullDrive

    class TellingDrive(NullDrive):
        def command(self, linear_m_s, angular_rad_s):
            NullDrive.command(self, linear_m_s, angular_rad_s)
            out("drive command %s %s" % (enc(linear_m_s), enc(angular_rad_s)))

        def stop(self):
            NullDrive.stop(self)
            out("drive stop")

    learner = Learner(Params(**dec(case["params"])), rng=Replay(dec(case["learner_uniforms"])))
    motion = Motion(rng=Replay(dec(case["motion_uniforms"])), **dec(case["settings"]))
    controller = LearnerController(learner, motion)
    sensor = ListSensor(dec(case["readings"]), case.get("fail_at"))
    drive = TellingDrive()
    clock = ManualClock()
    hazards = ScheduleHazards(case.get("bumps", []))

    def recorder(t, reading, c, hazard):
        out("record t=%s reading=%s phase=%d state=%d action=%d reward=%s hazard=%s "
            "linear=%s angular=%s" % (enc(t), enc(reading), c.phase, c.state, c.action,
                                      enc(c.reward), enc(hazard), enc(c.linear),
                                      enc(c.angular)))

    try:
        steps = run_loop(controller, sensor, drive, clock, interval=dec(case["interval"]),
                         duration=dec(case.get("duration")), max_steps=case.get("max_steps"),
                         hazards=hazards, recorder=recorder)
    except Exception as e:
        out(error_line("run_loop", e))
        steps = None
    out("end steps=%s clock=%s reads=%d commands=%d stops=%d drive=%s %s q=%s" % (
        enc(steps), enc(clock.t), sensor.reads, drive.commands, drive.stops,
        enc(drive.linear), enc(drive.angular), enc(learner.q)))


def run_errors(case, out):
    from minitaxis import Learner, Motion, Params, run_loop
    from minitaxis.ports import ManualClock, NullDrive

    for kwargs in case.get("params", []):
        try:
            p = Params(**dec(kwargs))
            out("params ok " + enc(p.to_dict()))
        except ValueError as e:
            out(error_line("params", e))
    for kwargs in case.get("motion", []):
        try:
            m = Motion(**dec(kwargs))
            out("motion ok " + enc(m.to_dict()))
        except ValueError as e:
            out(error_line("motion", e))
    for args in case.get("learner", []):
        try:
            Learner(*dec(args))
            out("learner ok")
        except ValueError as e:
            out(error_line("learner", e))
    for state in case.get("from_dict", []):
        try:
            Learner.from_dict(dec(state))
            out("from_dict ok")
        except ValueError as e:
            out(error_line("from_dict", e))
    for kwargs in case.get("run_loop", []):
        drive = NullDrive()
        try:
            run_loop(None, None, drive, ManualClock(), **dec(kwargs))
            out("run_loop ok")
        except ValueError as e:
            out(error_line("run_loop", e))
        out("drive stops=%d" % drive.stops)


def run_clock(case, out):
    from minitaxis.ports import MonotonicClock

    clock = MonotonicClock()
    t0 = clock.now()
    clock.sleep_until(t0 + 0.02)
    t1 = clock.now()
    out("clock float=%s advanced=%s" % (isinstance(t0, float), t1 - t0 >= 0.015))


def int_line(k, learner):
    return "int %d phase=%d state=%d action=%d reward=%d memory=%d steps=%d prev=%s q=%s" % (
        k, learner.phase, learner.state, learner.action, learner.reward, learner.memory,
        learner.steps, enc(learner.previous_reading), enc(learner.q))


def run_int(case, out):
    from minitaxis import IntLearner, Params
    from minitaxis.prng import XorShift32

    if "seed" in case:
        source = XorShift32(case["seed"])
        rng = source.next24
    else:
        rng = Replay(case["draws"])
    learner = IntLearner(Params(**dec(case["params"])), rng=rng)
    out("int params scale=%d constants=%s" % (learner.scale, enc(learner.to_dict()["constants"])))
    for k, token in enumerate(case["readings"]):
        before = enc(learner.to_dict())
        try:
            learner.step(dec(token))
        except ValueError as e:
            out(error_line("int %d" % k, e))
            out("unchanged=%s" % (enc(learner.to_dict()) == before))
            continue
        out(int_line(k, learner))
    state = learner.to_dict()
    restored = IntLearner.from_dict(json.loads(json.dumps(state)), rng=rng)
    out("int state " + enc(state))
    out("int restored_equal=%s" % (enc(restored.to_dict()) == enc(state)))


def run_intrt(case, out):
    from minitaxis import IntMotion, IntRunTumble
    from minitaxis.prng import XorShift32

    rng = XorShift32(case["seed"]).next24 if "seed" in case else Replay(case["draws"])
    try:
        controller = IntRunTumble(IntMotion(rng, **dec(case["settings"])),
                                  case.get("initial_phase", 1))
    except ValueError as e:
        out(error_line("intrt settings", e))
        return
    m = controller.motion
    out("intrt motion active=%d noise=%d passive=%d rate_min=%d span=%d"
        % (m.active, m.noise, m.passive, m.rate_min, m.span))
    for k, token in enumerate(case["readings"]):
        before = enc(controller.to_dict())
        try:
            controller.act(dec(token))
        except ValueError as e:
            out(error_line("intrt %d" % k, e))
            out("unchanged=%s" % (enc(controller.to_dict()) == before))
            continue
        out("intrt %d phase=%d state=%d action=%d reward=%d linear=%d angular=%d steps=%d"
            % (k, controller.phase, controller.state, controller.action, controller.reward,
               controller.linear, controller.angular, controller.steps))
    state = controller.to_dict()
    restored = IntRunTumble.from_dict(json.loads(json.dumps(state)), rng=rng)
    out("intrt state " + enc(state))
    out("intrt restored_equal=%s" % (enc(restored.to_dict()) == enc(state)))


def run_ticks(case, out):
    from minitaxis.ports import TicksClock

    period = case.get("period", 1 << 30)
    fake = FakeTicks(case["start"], period)
    clock = TicksClock(fake.ticks_ms, fake.ticks_diff)
    for step in case["steps"]:
        fake.advance(step)
        out("ticks raw=%d ms=%d" % (fake.ticks_ms(), clock.now_ms()))


class FakeTicks:
    """A ticks_ms source that wraps at ``period`` ms, with MicroPython's ticks_diff."""

    def __init__(self, start, period):
        self.t = start
        self.period = period

    def advance(self, ms):
        self.t += ms

    def ticks_ms(self):
        return self.t % self.period

    def ticks_diff(self, a, b):
        half = self.period // 2
        return ((a - b + half) % self.period) - half


RUNNERS = {"learner": run_learner, "int": run_int, "intrt": run_intrt, "ticks": run_ticks,
           "motion": run_motion,
           "loop": run_loop_case,
           "errors": run_errors, "clock": run_clock}


def run_lines(lines, out):
    """Run every case in ``lines`` (JSON texts), writing event lines with ``out``."""
    for n, line in enumerate(lines):
        line = line.strip()
        if not line:
            continue
        case = json.loads(line)
        out("case %d %s %s" % (n, case["kind"], case.get("name", "")))
        RUNNERS[case["kind"]](case, out)


def main(argv):
    if len(argv) != 3:
        print("usage: %s LIBDIR CASES.jsonl" % argv[0])
        return 2
    sys.path.insert(0, argv[1])
    with open(argv[2]) as f:
        run_lines(f, print)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
