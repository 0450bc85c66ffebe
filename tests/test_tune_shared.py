"""Tuners that share a study, and tuning over a network: every wait bounded, nothing silent.

- three ``minitaxis tune`` processes on one SQLite study all finish, and the study holds
  the trials asked for, none failed;
- a tuner killed with SIGKILL mid-trial, then two tuners on its study: they finish it, and
  the dead one's trial alone is failed, once its heartbeat is older than the grace period
  (shortened here to keep the test short); a tuner killed between asking for a trial and
  its first heartbeat leaves no trial running forever;
- ``--scheduler`` to a peer that accepts and never answers: one line, exit 1, within
  ``--scheduler-timeout``; SIGTERM meanwhile: exit 143 at once; a scheduler without
  workers: "no workers after N s"; a scheme Dask does not speak: exit 2;
- ``--workers``: the LocalCluster listens on loopback only and its dashboard is off;
- ``--scheduler tls://``: a real TLS scheduler and worker (certificates made with
  ``openssl``), reached with Dask's TLS configuration; without it, one line;
- storages that are read-only, not a database, or hold a damaged study: one line.
"""

import json
import os
import shutil
import signal
import socket
import sqlite3
import subprocess
import sys
import threading
import time
import urllib.request

import pytest

optuna = pytest.importorskip("optuna")
pytest.importorskip("distributed")

import support  # noqa: E402
from ros2_helpers import require_tool  # noqa: E402
from sim import tune  # noqa: E402

# The CLI with the heartbeat shortened (0.5 s, dead after 15 s): the same code, shorter waits,
# with a margin for a loaded machine.
FAST_HEARTBEAT = ("import sys, sim.tune.study as s; s.HEARTBEAT_S = 0.5; s.GRACE_S = 15; "
                  "from minitaxis.cli import main; sys.exit(main(sys.argv[1:]))")
CLI = [sys.executable, "-c", FAST_HEARTBEAT]
SMALL = ["--controller", "random-walk", "--scenario", "gaussian-orientation", "--seeds", "1",
         "--duration", "20"]


def url(path):
    return "sqlite:///" + str(path)


def trial_states(db, name="random-walk"):
    study = optuna.load_study(study_name=name, storage=url(db))
    return [t.state.name for t in study.get_trials(deepcopy=False)]


def _beating(db):
    """The number of trials with a heartbeat."""
    con = sqlite3.connect(db)
    try:
        return con.execute("select count(*) from trial_heartbeats").fetchone()[0]
    finally:
        con.close()


def start(*argv, **kw):
    return subprocess.Popen(CLI + [str(a) for a in argv], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, **kw)


def test_three_tuners_on_one_study_share_it(tmp_path):
    db = tmp_path / "shared.db"
    tuners = 3
    trials = 3 * tuners
    procs = [start("tune", *SMALL, "--trials", trials, "--storage", url(db),
                   "--format", "json") for k in range(tuners)]
    outs = [p.communicate(timeout=300) for p in procs]
    for p, (out, err) in zip(procs, outs):
        assert p.returncode == 0, err
        assert "dropped" not in err and "Traceback" not in err, err
        assert json.loads(out)["trials_complete"] >= trials
    got = trial_states(db)
    assert got.count("COMPLETE") >= trials
    assert "FAIL" not in got and "RUNNING" not in got, got  # no tuner failed another's trial


def test_a_killed_tuners_trial_alone_is_failed_by_two_live_ones(tmp_path):
    """Two tuners share the study a third one died in: they finish it, and they fail the
    dead one's trials (their heartbeats stopped), none of their own."""
    db = tmp_path / "k.db"
    slow = ["--controller", "random-walk", "--scenario", "angled-lamp", "--seeds", "4",
            "--duration", "3000", "--storage", url(db)]
    victim = start("tune", *slow, "--trials", "50")
    first = tune.batch_trials(20)  # its first batch: 5 starts x 4 seeds per trial
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # until it has asked its first batch, each with a beat
        time.sleep(0.2)
        if db.exists():
            try:
                if trial_states(db).count("RUNNING") == first == _beating(db):
                    break
            except Exception:  # the study is being created
                continue
    victim.send_signal(signal.SIGKILL)
    victim.wait(30)
    running = trial_states(db).count("RUNNING")  # k of one batch (the batch engine)
    assert running >= 1
    # it died a minute ago (beyond the 15 s grace): the live ones need not outlast the grace
    con = sqlite3.connect(db)
    con.execute("update trial_heartbeats set heartbeat = datetime(heartbeat, '-60 seconds')")
    con.commit()
    con.close()
    target = trial_states(db).count("COMPLETE") + 8
    live = [start("tune", *slow, "--trials", target) for _ in range(2)]
    for p in live:
        out, err = p.communicate(timeout=300)
        assert p.returncode == 0, err
        assert "dropped" not in err, err
    got = trial_states(db)
    assert got.count("FAIL") == running and "RUNNING" not in got, got
    assert got.count("COMPLETE") >= target


ASK_AND_DIE = """
import os, signal, sys
from sim.tune import study as s
storage = s.check_storage(sys.argv[1])
study = s.open_study(storage, "raced", {"direction": "maximize"}, 0)
study.ask()  # RUNNING from here, its first heartbeat not yet recorded
os.kill(os.getpid(), signal.SIGKILL)
"""


def test_a_tuner_killed_between_ask_and_its_first_heartbeat_leaves_no_trial_running(tmp_path):
    """The race: a real tuner process asks Optuna for a trial and is killed (SIGKILL) before
    its first heartbeat. Optuna's own check passes over a running trial without a
    heartbeat; ours fails it once it started longer ago than the grace period, and not
    before (it may be a live tuner's, a moment from its first beat)."""
    db = tmp_path / "race.db"
    p = subprocess.run([sys.executable, "-c", ASK_AND_DIE, url(db)], capture_output=True,
                       text=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert trial_states(db, "raced") == ["RUNNING"] and _beating(db) == 0
    storage = tune.check_storage(url(db))
    try:
        tune.open_study(storage, "raced", {"direction": "maximize"}, 0)  # fails stale trials
        assert trial_states(db, "raced") == ["RUNNING"]  # younger than the grace: left alone
    finally:
        tune.close_storage(storage)
    # it was asked a minute ago (beyond the grace period): time passes, nothing else changes
    con = sqlite3.connect(db)
    con.execute("update trials set datetime_start = datetime(datetime_start, '-60 seconds')")
    con.commit()
    con.close()
    storage = tune.check_storage(url(db))
    try:
        tune.open_study(storage, "raced", {"direction": "maximize"}, 0)
    finally:
        tune.close_storage(storage)
    assert trial_states(db, "raced") == ["FAIL"]


def _silent_peer():
    """A TCP server that accepts and never answers (the hostile pass's hang)."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(16)
    held = []

    def accept():
        while True:
            try:
                held.append(srv.accept()[0])
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    return srv, "tcp://127.0.0.1:%d" % srv.getsockname()[1], held


def test_a_silent_scheduler_is_one_line_within_the_timeout(tmp_path):
    srv, address, held = _silent_peer()
    try:
        t0 = time.monotonic()
        p = start("tune", *SMALL, "--trials", "1", "--storage", url(tmp_path / "s.db"),
                  "--scheduler", address, "--scheduler-timeout", "2")
        out, err = p.communicate(timeout=60)
        took = time.monotonic() - t0
        assert p.returncode == 1, err
        assert err.count("\n") == 1 and "did not complete the handshake within 2 s" in err, err
        assert took < 20, took
        assert optuna.get_all_study_names(url(tmp_path / "s.db")) == []  # no study made

        before = len(held)
        p = start("tune", *SMALL, "--trials", "1", "--storage", url(tmp_path / "s.db"),
                  "--scheduler", address, "--scheduler-timeout", "600")
        deadline = time.monotonic() + 60
        while len(held) == before and time.monotonic() < deadline:  # in the handshake wait
            time.sleep(0.05)
        t0 = time.monotonic()
        p.send_signal(signal.SIGTERM)
        out, err = p.communicate(timeout=60)
        assert p.returncode == 143, err
        assert time.monotonic() - t0 < 5 and "Traceback" not in err, err
    finally:
        srv.close()


def test_a_scheduler_without_workers_says_so(tmp_path):
    with support.dask_cluster(tmp_path, workers=0) as address:
        p = start("tune", *SMALL, "--trials", "1", "--storage", url(tmp_path / "w.db"),
                  "--scheduler", address, "--scheduler-timeout", "2")
        out, err = p.communicate(timeout=60)
    assert p.returncode == 1, err
    assert err.count("\n") == 1 and "has no workers after 2 s" in err, err


def test_the_local_cluster_listens_on_loopback_and_its_dashboard_is_off():
    psutil = pytest.importorskip("psutil")
    from sim.tune import cluster

    local, client = cluster.local_cluster(1)
    try:
        ports = []
        me = psutil.Process()
        for p in [me] + me.children(recursive=True):
            ports += [c.laddr for c in p.net_connections(kind="inet")
                      if c.status == psutil.CONN_LISTEN]
        assert ports and all(a.ip == "127.0.0.1" for a in ports), ports
        http = [s.getsockname()[1] for s in local.scheduler.http_server._sockets.values()]
        for port in http:
            assert urllib.request.urlopen("http://127.0.0.1:%d/health" % port,
                                          timeout=5).status == 200
            for path in ("/status", "/info/main/workers.html", "/json/index.html", "/metrics"):
                with pytest.raises(urllib.error.HTTPError, match="404"):
                    urllib.request.urlopen("http://127.0.0.1:%d%s" % (port, path), timeout=5)
        assert 8787 not in [a.port for a in ports]
    finally:
        client.close()
        local.close()


def _certificates(directory, openssl):
    """A CA, and a certificate and key it signed for 127.0.0.1 (scheduler, worker, client)."""
    def run(*args):
        subprocess.run([openssl] + list(args), cwd=directory, check=True,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    run("req", "-x509", "-newkey", "rsa:2048", "-nodes", "-days", "1", "-subj", "/CN=test-ca",
        "-keyout", "ca.key", "-out", "ca.pem")
    (directory / "san.cnf").write_text("subjectAltName=IP:127.0.0.1\n")
    run("req", "-newkey", "rsa:2048", "-nodes", "-subj", "/CN=127.0.0.1", "-keyout", "node.key",
        "-out", "node.csr")
    run("x509", "-req", "-in", "node.csr", "-CA", "ca.pem", "-CAkey", "ca.key",
        "-CAcreateserial", "-days", "1", "-extfile", "san.cnf", "-out", "node.pem")
    return [str(directory / n) for n in ("ca.pem", "node.pem", "node.key")]


def test_a_tls_scheduler_is_reached_with_dasks_tls_configuration(tmp_path):
    openssl = require_tool(shutil.which("openssl"), "openssl", "apt install openssl")
    ca, cert, key = _certificates(tmp_path, openssl)
    tls = ["--tls-ca-file", ca, "--tls-cert", cert, "--tls-key", key]
    with support.dask_cluster(tmp_path, 1, ["--protocol", "tls"] + tls) as address:
        assert address.startswith("tls://127.0.0.1:")
        env = dict(os.environ, DASK_DISTRIBUTED__COMM__TLS__CA_FILE=ca,
                   DASK_DISTRIBUTED__COMM__TLS__CLIENT__CERT=cert,
                   DASK_DISTRIBUTED__COMM__TLS__CLIENT__KEY=key)
        p = start("tune", *SMALL, "--trials", "2", "--storage", url(tmp_path / "t.db"),
                  "--scheduler", address, "--format", "json", env=env)
        out, err = p.communicate(timeout=180)
        assert p.returncode == 0, err
        assert json.loads(out)["trials_complete"] == 2
        p = start("tune", *SMALL, "--trials", "2", "--storage", url(tmp_path / "u.db"),
                  "--scheduler", address, "--scheduler-timeout", "2")  # no certificate
        out, err = p.communicate(timeout=60)
        assert p.returncode == 1 and err.count("\n") == 1, err


def run_main(capsys, *argv):
    from minitaxis.cli import main

    status = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return status, out, err


@pytest.mark.parametrize("address", ["foo://x:1", "tcp://host", "tcp://h:99999", "inproc://x",
                                     "tcp://" + "a" * 5000 + ":1", "tcp://" + "a" * 70 + ":1"])
def test_a_scheduler_address_dask_does_not_speak_is_exit_2(tmp_path, capsys, address):
    status, out, err = run_main(capsys, "tune", *SMALL, "--trials", "1", "--storage",
                                url(tmp_path / "a.db"), "--scheduler", address)
    assert status == 2 and err.count("\n") == 1 and len(err) < 400, err
    assert "expected tcp://HOST:PORT or tls://HOST:PORT" in err


def test_storages_that_cannot_hold_the_study_are_one_line(tmp_path, capsys):
    base = ["tune", *SMALL, "--trials", "1"]
    assert run_main(capsys, *base, "--storage", url(tmp_path / "ok.db"))[0] == 0
    (tmp_path / "garbage.db").write_bytes(b"\x00" * 4096)
    damaged = tmp_path / "damaged.db"
    shutil.copy(tmp_path / "ok.db", damaged)
    con = sqlite3.connect(damaged)
    con.execute("update study_user_attributes set value_json = '{not json'")
    con.commit()
    con.close()
    for storage, expected in (
            ("sqlite:///file:%s?mode=ro&uri=true" % (tmp_path / "ok.db"), "is read-only"),
            (url(tmp_path / "garbage.db"), "is not an SQLite database"),
            (url(tmp_path), "is not a regular file"),
            (url(damaged), "cannot be read from the storage: JSONDecodeError")):
        status, out, err = run_main(capsys, *base, "--storage", storage)
        assert status in (1, 2) and err.count("\n") == 1, err
        assert expected in err, err


POP = """
import sys, optuna
from sim.tune import study as s
optuna.logging.set_verbosity(optuna.logging.WARNING)
study = optuna.load_study(study_name="race", storage=s.check_storage(sys.argv[1]))
s.claim_waiting_atomically(study)
print(" ".join(str(study._pop_waiting_trial_id()) for _ in range(int(sys.argv[2]))))
"""


def test_tuners_popping_enqueued_trials_at_once_never_get_the_same_one(tmp_path):
    """Optuna pops an enqueued trial by reading its state and then writing RUNNING, which
    on SQLite (no ``SELECT ... FOR UPDATE``) lets two processes both pop it: three tuners
    started together ran trial 0, the code defaults, twice and dropped one result. Four
    processes here pop 40 enqueued trials at once; each trial goes to exactly one (on
    Optuna's own pop, 1 to 15 of them went to two in three tries)."""
    db = tmp_path / "race.db"
    storage = tune.check_storage(url(db))
    try:
        study = optuna.create_study(study_name="race", storage=storage)
        for i in range(40):
            study.enqueue_trial({"x": float(i)})
    finally:
        tune.close_storage(storage)
    procs = [subprocess.Popen([sys.executable, "-c", POP, url(db), "15"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(4)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert all(p.returncode == 0 for p in procs), [err for _, err in outs]
    popped = [w for out, _ in outs for w in out.split() if w != "None"]
    assert len(popped) == 40 and len(set(popped)) == 40, sorted(popped)
    assert trial_states(db, "race") == ["RUNNING"] * 40
