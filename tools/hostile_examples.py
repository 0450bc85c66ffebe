#!/usr/bin/env python3
"""Rerun every example of the project's second hostile pass and say how each ends.

Usage::

    python tools/hostile_examples.py [--only SUBSTRING] [--keep]

Each example runs the real command line (``python -m`` of this checkout's
``minitaxis``) in a scratch folder, the way the pass ran it, and is judged by
its documented behaviour: one line on stderr and exit status 2 (a usage error,
nothing touched), 1 (a runtime fault, one line), or the behaviour the docs
describe (a live run's log untouched and resumable, a moved folder resuming,
two tuners sharing a study). Prints one row per example and exits 1 if any
does not behave. DDS examples run Cyclone DDS on loopback only (no robot on
the LAN is touched). Needs the test extra (``pip install -e '.[test]'``).
"""

import argparse
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MAIN = "import sys; sys.path.insert(0, %r); from minitaxis.cli import main; sys.exit(main())" \
    % ROOT
LOOPBACK_URI = ("<CycloneDDS><Domain Id='any'><General><Interfaces><NetworkInterface name='lo'/>"
                "</Interfaces><AllowMulticast>false</AllowMulticast></General><Discovery>"
                "<ParticipantIndex>auto</ParticipantIndex><Peers><Peer Address='127.0.0.1'/>"
                "</Peers></Discovery></Domain></CycloneDDS>")
BENCH = ["run", "--sensor", "tsl2591:emulated=200", "--drive", "none", "--interval", "0.1"]
TUNE = ["tune", "--scenario", "gaussian-orientation", "--seeds", "1", "--duration", "20"]
EXAMPLES = []


def example(cls, text):
    def add(fn):
        EXAMPLES.append((cls, text, fn))
        return fn
    return add


class Ctx:
    """A scratch folder and helpers to run the command line in it."""

    def __init__(self, root):
        self.root = root
        self.env = dict(os.environ, CYCLONEDDS_URI=LOOPBACK_URI, PYTHONPATH=ROOT,
                        ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                        ROS_DOMAIN_ID=str(100 + os.getpid() % 100))
        self.env.pop("RMW_IMPLEMENTATION", None)

    def path(self, *parts):
        return os.path.join(self.root, *parts)

    def run(self, *argv, timeout=120, env=None):
        p = subprocess.run([sys.executable, "-c", MAIN] + [str(a) for a in argv], cwd=self.root,
                           env=env or self.env, capture_output=True, text=True, timeout=timeout)
        return p.returncode, p.stdout, p.stderr

    def start(self, *argv, env=None):
        return subprocess.Popen([sys.executable, "-c", MAIN] + [str(a) for a in argv],
                                cwd=self.root, env=env or self.env, stdout=subprocess.PIPE,
                                stderr=subprocess.PIPE, text=True)


def one_line(code, out, err, status, needle=""):
    lines = err.strip().splitlines()
    ok = code == status and len(lines) == 1 and len(lines[0]) < 600 and needle in err \
        and "Traceback" not in err
    return ok, "exit %d: %s" % (code, (lines[-1] if lines else "(no message)")[:150])


def rows(path):
    sys.path.insert(0, ROOT)
    from minitaxis.trace import read_rows

    return read_rows(path)[0]


def live_run(ctx, log, ck):
    """A run writing ``log`` until killed (started, and waited for until it has rows)."""
    proc = ctx.start(*BENCH, "--log", log, "--checkpoint", ck)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if len(rows(log)) >= 5:
                return proc
        except Exception:
            pass
        time.sleep(0.05)
    proc.kill()
    raise RuntimeError("the live run did not start")


# -- data loss ---------------------------------------------------------------------------------

@example("data loss", "a hard link or a symlink to a live log: refused; the live log untouched "
                      "and its run resumes")
def _(ctx):
    proc = live_run(ctx, ctx.path("live.csv"), ctx.path("live.json"))
    try:
        os.link(ctx.path("live.csv"), ctx.path("hard.csv"))
        os.symlink(ctx.path("live.csv"), ctx.path("soft.csv"))
        results = [ctx.run(*BENCH, "--steps", 10, "--log", name, "--checkpoint",
                           "other-%s.json" % name) for name in ("hard.csv", "soft.csv")]
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    before = len(rows(ctx.path("live.csv")))
    resumed = ctx.run(*BENCH, "--steps", 3, "--log", "live.csv", "--checkpoint", "live.json",
                      "--resume")
    ok = all(one_line(*r, 2, "is in use by another run")[0] for r in results) \
        and resumed[0] == 0 and len(rows(ctx.path("live.csv"))) == before + 3
    return ok, one_line(*results[0], 2)[1] + "; resumed: exit %d" % resumed[0]


@example("data loss", "an existing log with another checkpoint: refused, not truncated")
def _(ctx):
    ctx.run(*BENCH, "--steps", 3, "--log", "a.csv", "--checkpoint", "a.json")
    data = open(ctx.path("a.csv"), "rb").read()
    r = ctx.run(*BENCH, "--steps", 3, "--log", "a.csv", "--checkpoint", "b.json")
    ok, said = one_line(*r, 2, "holds")
    return ok and open(ctx.path("a.csv"), "rb").read() == data, said


@example("data loss", "--log x.json --checkpoint x.json")
def _(ctx):
    return one_line(*ctx.run(*BENCH, "--steps", 3, "--log", "x.json", "--checkpoint",
                             "x.json"), 2, "the same file")


@example("data loss", "a log on the checkpoint's lock or journal path")
def _(ctx):
    a = one_line(*ctx.run(*BENCH, "--steps", 3, "--log", "x.json.lock", "--checkpoint",
                          "x.json"), 2, "lock file")
    b = ctx.run(*BENCH, "--steps", 3, "--checkpoint", "y.json")
    os.unlink(ctx.path("y.json"))
    c = one_line(*ctx.run(*BENCH, "--steps", 3, "--checkpoint", "y.json"), 2, "holds")
    return a[0] and b[0] == 0 and c[0], a[1] + " | journal kept: " + c[1]


@example("data loss", "NaN odometry from another publisher (dds): a drive fault, never a row")
def _(ctx):
    twin = ctx.start("twin", "--transport", "dds", "--scenario", "angled-lamp")
    hostile = subprocess.Popen([sys.executable, "-c", HOSTILE_ODOM], env=ctx.env, cwd=ctx.root)
    try:
        time.sleep(3)
        r = ctx.run("run", "--drive", "create3", "--transport", "dds", "--sensor",
                    "tsl2591:emulated=200", "--interval", "0.1", "--steps", 300, "--log",
                    "robot.csv", timeout=120)
    finally:
        for p in (hostile, twin):
            p.send_signal(signal.SIGTERM)
            p.wait(20)
    logged = rows(ctx.path("robot.csv"))
    fault = [line for line in r[2].splitlines() if "failed" in line]
    ok = r[0] == 1 and len(fault) == 1 and "malformed" in fault[0] and all(
        math.isfinite(x.x) for x in logged)
    return ok, "exit %d: %s (%d rows, all finite)" % (r[0], (fault or ["?"])[0][:110],
                                                       len(logged))


HOSTILE_ODOM = """
import math, sys, time
sys.path.insert(0, %r)
from hal.ros2 import contract, messages, transport
tr = transport.open_transport("dds")
pub = tr.publisher("/odom", messages.ODOMETRY, contract.SENSOR)
time.sleep(5)
while True:
    pub.publish(messages.Odom(time.time(), math.nan, 0.0, 0.0, 0.0, 0.0))
    time.sleep(0.05)
""" % ROOT


@example("data loss", "two tune processes on one study: both finish, no trial failed")
def _(ctx):
    procs = [ctx.start(*TUNE, "--trials", 6, "--storage", "sqlite:///shared.db")
             for _ in range(2)]
    outs = [p.communicate(timeout=300) for p in procs]
    sys.path.insert(0, ROOT)
    import optuna

    study = optuna.load_study(study_name="learner", storage="sqlite:///" +
                              ctx.path("shared.db"))
    states = [t.state.name for t in study.trials]
    ok = all(p.returncode == 0 for p in procs) and "FAIL" not in states
    return ok, "exits %s; trials %s" % ([p.returncode for p in procs],
                                        dict((s, states.count(s)) for s in set(states)))


# -- bounds -----------------------------------------------------------------------------------

@example("bounds", "tune --space interval=1e-9:1e-8:log")
def _(ctx):
    return one_line(*ctx.run(*TUNE, "--trials", 1, "--space", "interval=1e-9:1e-8:log"), 2,
                    "0.001 <= x")


@example("bounds", "a presets file with interval = 1e-9")
def _(ctx):
    with open(ctx.path("p.toml"), "w") as f:
        f.write("[learner]\ninterval = 1e-9\n")
    return one_line(*ctx.run("compare", "--controller", "learner", "--presets", "p.toml",
                             "--duration", "5", "--seeds", "1"), 2, "interval")


@example("bounds", "tune --space epsilon=0:5: refused before the study; the corrected command "
                   "runs")
def _(ctx):
    a = ctx.run(*TUNE, "--trials", 1, "--space", "epsilon=0:5",
                "--storage", "sqlite:///e.db")
    b = ctx.run(*TUNE, "--trials", 1, "--space", "epsilon=0:0.5",
                "--storage", "sqlite:///e.db")
    ok, said = one_line(*a, 2, "epsilon=5.0 is out of range")
    return ok and b[0] == 0, said + "; corrected: exit %d" % b[0]


@example("bounds", "profile of 20,000 distances (which sim could not load)")
def _(ctx):
    d = ",".join("%g" % (i * 0.001) for i in range(20000))
    return one_line(*ctx.run("profile", "--sensor", "tsl2591:emulated=200", "--distances", d,
                             "--out", "p.csv"), 2, "at most 2000")


# -- confinement ------------------------------------------------------------------------------

def _sim_dir(ctx, name):
    ctx.run("sim", "--duration", "3", "--scenario", "gaussian-orientation", "--seeds", 1,
            "--out", name)
    return ctx.path(name)


@example("confinement", "report DIR with scenario names '/abs/path' and '../x' in summary.json")
def _(ctx):
    said = []
    for bad in ("/tmp/minitaxis-hostile-abs", "../x"):
        d = _sim_dir(ctx, "s%d" % len(said))
        doc = json.load(open(os.path.join(d, "summary.json")))
        doc["scenarios"][bad] = doc["scenarios"].pop("gaussian-orientation")
        for r in doc["runs"]:
            r["scenario"] = bad
        json.dump(doc, open(os.path.join(d, "summary.json"), "w"))
        before = set(os.listdir(ctx.root))
        code, out, err = ctx.run("report", d, "--out", "r%d" % len(said))
        after = set(os.listdir(ctx.root))
        inside = all(p.startswith(ctx.path("r%d" % len(said))) for p in out.split())
        said.append((code == 0 and after - before == {"r%d" % len(said)} and inside
                     and not os.path.exists("/tmp/minitaxis-hostile-abs-trajectories.png"),
                     "exit %d, files only in the report folder" % code))
    return all(s[0] for s in said), said[0][1]


@example("confinement", "a trace of /dev/zero, and a FIFO, in summary.json")
def _(ctx):
    d = _sim_dir(ctx, "z")
    doc = json.load(open(os.path.join(d, "summary.json")))
    doc["runs"][0]["trace"] = "/dev/zero"
    json.dump(doc, open(os.path.join(d, "summary.json"), "w"))
    a = one_line(*ctx.run("report", d, timeout=60), 2, "plain file name")
    doc["runs"][0]["trace"] = "fifo.csv"
    json.dump(doc, open(os.path.join(d, "summary.json"), "w"))
    os.mkfifo(os.path.join(d, "fifo.csv"))
    b = one_line(*ctx.run("report", d, timeout=60), 2, "not a regular file")
    return a[0] and b[0], a[1] + " | " + b[1]


# -- crashes ----------------------------------------------------------------------------------

@example("crashes", "a 65,536-character namespace on dds; a 300-character topic on rclpy")
def _(ctx):
    a = one_line(*ctx.run("probe", "--drive", "create3:/" + "a" * 65536, "--transport", "dds"),
                 2, "too long")
    b = one_line(*ctx.run("probe", "--sensor", "ros:/" + "a" * 300, "--transport", "rclpy"),
                 2, "too long")
    return a[0] and b[0], a[1][:90] + " | " + b[1][:60]


@example("crashes", "--interval, --odom-timeout, --max-reading-age, profile --every 1e300")
def _(ctx):
    results = [one_line(*ctx.run(*BENCH[:-2], opt, "1e300", "--steps", 1), 2, "out of range")
               for opt in ("--interval", "--odom-timeout", "--max-reading-age")]
    results.append(one_line(*ctx.run("profile", "--sensor", "tsl2591:emulated=200",
                                     "--distances", "0,1,2", "--every", "1e300", "--out",
                                     "p.csv"), 2, "out of range"))
    return all(r[0] for r in results), results[0][1]


@example("crashes", "a checkpoint storing interval 1e300, and one with a 10**400 int")
def _(ctx):
    ctx.run(*BENCH, "--steps", 2, "--checkpoint", "c.json")
    doc = json.load(open(ctx.path("c.json")))
    doc["run"]["interval"] = 1e300
    json.dump(doc, open(ctx.path("c.json"), "w"))
    a = one_line(*ctx.run(*BENCH, "--steps", 2, "--checkpoint", "c.json", "--resume"), 2,
                 "run.interval")
    text = open(ctx.path("c.json")).read().replace('"decisions": 2', '"decisions": ' + "1" * 401)
    open(ctx.path("c.json"), "w").write(text)
    b = one_line(*ctx.run(*BENCH, "--steps", 2, "--checkpoint", "c.json", "--resume"), 2,
                 "out of range")
    return a[0] and b[0], a[1][:100] + " | " + b[1][-60:]


@example("crashes", "tune --scheduler foo://...")
def _(ctx):
    return one_line(*ctx.run(*TUNE, "--trials", 1, "--scheduler", "foo://host:1"), 2,
                    "expected tcp://HOST:PORT or tls://HOST:PORT")


@example("crashes", "a corrupt SQLite file; damaged study metadata")
def _(ctx):
    open(ctx.path("bad.db"), "wb").write(b"garbage" * 100)
    a = one_line(*ctx.run(*TUNE, "--trials", 1, "--storage", "sqlite:///bad.db"), 2,
                 "not an SQLite database")
    ctx.run(*TUNE, "--trials", 1, "--storage", "sqlite:///meta.db")
    import sqlite3

    con = sqlite3.connect(ctx.path("meta.db"))
    con.execute("update study_user_attributes set value_json = '{not json'")
    con.commit()
    con.close()
    b = one_line(*ctx.run(*TUNE, "--trials", 2, "--storage", "sqlite:///meta.db"), 2,
                 "JSONDecodeError")
    return a[0] and b[0], a[1][:90] + " | " + b[1][-70:]


@example("crashes", "summary.json with NaN, strings as numbers, deep nesting")
def _(ctx):
    d = _sim_dir(ctx, "n")
    good = open(os.path.join(d, "summary.json")).read()
    said = []
    doc = json.loads(good)
    doc["runs"][0]["arrival_s"] = float("nan")
    for text in (json.dumps(doc), good.replace('"seed": 0', '"seed": "zero"', 1),
                 good[:-2] + ', "deep": ' + "[" * 5000 + "]" * 5000 + "}\n"):
        open(os.path.join(d, "summary.json"), "w").write(text)
        said.append(one_line(*ctx.run("report", d, timeout=60), 2))
    return all(s[0] for s in said), " | ".join(s[1][-50:] for s in said)


# -- hangs ------------------------------------------------------------------------------------

@example("hangs", "tune --scheduler to a peer that accepts and never answers; SIGTERM meanwhile")
def _(ctx):
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)
    held = []
    threading.Thread(target=lambda: [held.append(srv.accept()) for _ in range(8)],
                     daemon=True).start()
    address = "tcp://127.0.0.1:%d" % srv.getsockname()[1]
    t0 = time.monotonic()
    a = one_line(*ctx.run(*TUNE, "--trials", 1, "--scheduler", address,
                          "--scheduler-timeout", "3"), 1, "did not complete the handshake")
    took = time.monotonic() - t0
    p = ctx.start(*TUNE, "--trials", 1, "--scheduler", address)
    time.sleep(3)
    t1 = time.monotonic()
    p.send_signal(signal.SIGTERM)
    p.communicate(timeout=60)
    srv.close()
    return a[0] and took < 20 and p.returncode == 143 and time.monotonic() - t1 < 5, \
        "%s (%.1f s); SIGTERM: exit %d in %.1f s" % (a[1][:80], took, p.returncode,
                                                     time.monotonic() - t1)


@example("hangs", "a scheduler with no workers")
def _(ctx):
    info = ctx.path("scheduler.json")
    sched = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host",
                              "127.0.0.1", "--port", "0", "--no-dashboard", "--scheduler-file",
                              info], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        while not os.path.exists(info) or not open(info).read().strip():
            time.sleep(0.1)
        address = json.load(open(info))["address"]
        return one_line(*ctx.run(*TUNE, "--trials", 1, "--scheduler", address,
                                 "--scheduler-timeout", "3"), 1, "has no workers after 3 s")
    finally:
        sched.terminate()
        sched.wait(20)


@example("hangs", "--log FIFO")
def _(ctx):
    os.mkfifo(ctx.path("fifo"))
    return one_line(*ctx.run(*BENCH, "--steps", 3, "--log", "fifo", timeout=30), 2, "FIFO")


# -- moved folders ----------------------------------------------------------------------------

@example("moved folders", "a run folder that was moved resumes")
def _(ctx):
    os.mkdir(ctx.path("run"))
    ctx.run(*BENCH, "--steps", 4, "--log", "run/log.csv", "--checkpoint", "run/ck.json")
    shutil.move(ctx.path("run"), ctx.path("moved"))
    r = ctx.run(*BENCH, "--steps", 4, "--log", "moved/log.csv", "--checkpoint", "moved/ck.json",
                "--resume")
    return r[0] == 0 and len(rows(ctx.path("moved", "log.csv"))) == 8, "exit %d, %d rows" % (
        r[0], len(rows(ctx.path("moved", "log.csv"))))


# -- messages ---------------------------------------------------------------------------------

@example("messages", "a read-only SQLite storage says so")
def _(ctx):
    ctx.run(*TUNE, "--trials", 1, "--storage", "sqlite:///ro.db")
    url = "sqlite:///file:%s?mode=ro&uri=true" % ctx.path("ro.db")
    return one_line(*ctx.run(*TUNE, "--trials", 2, "--storage", url), 2, "is read-only")


@example("messages", "--checkpoint DIR says it is a directory")
def _(ctx):
    os.mkdir(ctx.path("d"))
    return one_line(*ctx.run(*BENCH, "--steps", 2, "--checkpoint", "d"), 2, "is a directory")


@example("messages", "an empty log says it is empty; a NUL-filled log is one short line")
def _(ctx):
    ctx.run(*BENCH, "--steps", 3, "--log", "e.csv", "--checkpoint", "e.json")
    open(ctx.path("e.csv"), "wb").close()
    a = one_line(*ctx.run(*BENCH, "--steps", 2, "--log", "e.csv", "--checkpoint", "e.json",
                          "--resume"), 2, "is empty")
    open(ctx.path("e.csv"), "wb").write(b"\x00" * 80000)
    b = one_line(*ctx.run(*BENCH, "--steps", 2, "--log", "e.csv", "--checkpoint", "e.json",
                          "--resume"), 2)
    return a[0] and b[0] and len(b[1]) < 400, a[1][-60:] + " | " + b[1][-70:]


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default="", help="run the examples whose text has this")
    parser.add_argument("--keep", action="store_true", help="keep the scratch folders")
    args = parser.parse_args(argv)
    failed = 0
    width = max(len(c) for c, _, _ in EXAMPLES)
    for cls, text, fn in EXAMPLES:
        if args.only not in text and args.only not in cls:
            continue
        root = tempfile.mkdtemp(prefix="minitaxis-hostile-")
        t0 = time.monotonic()
        try:
            ok, said = fn(Ctx(root))
        except Exception as e:  # the example itself could not run: a failure, said
            ok, said = False, "could not run: %r" % (e,)
        finally:
            if not args.keep:
                shutil.rmtree(root, ignore_errors=True)
        failed += not ok
        print("%-4s %-*s %5.1f s  %s\n     %s %s" % ("ok" if ok else "FAIL", width, cls,
                                                   time.monotonic() - t0, text, " " * width,
                                                   said), flush=True)
    print("%d examples, %d behave, %d do not" % (
        sum(1 for c, t, _ in EXAMPLES if args.only in t or args.only in c),
        sum(1 for c, t, _ in EXAMPLES if args.only in t or args.only in c) - failed, failed))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
