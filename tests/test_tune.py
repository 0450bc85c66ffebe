"""``minitaxis tune``: the optimizer finds a known optimum, studies resume exactly, survive
SIGTERM, run on real Dask clusters, reproduce with a seed, and write settings the other
commands load; bad input is one line, exit 2, and leaves a study untouched."""

import hashlib
import json
import signal
import sqlite3
import subprocess
import sys
import time

import pytest

optuna = pytest.importorskip("optuna")

from minitaxis import controllers  # noqa: E402
from minitaxis.cli import build_parser  # noqa: E402
from minitaxis.errors import BadParameter  # noqa: E402
from minitaxis.motion import Motion  # noqa: E402
from minitaxis.params import Params  # noqa: E402
from run_support import CLI  # noqa: E402
from sim import presets, tune  # noqa: E402
import support  # noqa: E402

# A small, fast study: one scenario, 5 runs of 60 s per trial.
SMALL = ["--scenario", "angled-lamp", "--seeds", "1", "--duration", "60"]


def url(path):
    return "sqlite:///" + str(path)


def load(path, name):
    return optuna.load_study(study_name=name, storage=url(path))


def states(study):
    return [t.state.name for t in study.get_trials(deepcopy=False)]


def complete(study):
    return [t for t in study.get_trials(deepcopy=False) if t.state.name == "COMPLETE"]


# -- the optimizer --------------------------------------------------------------------------

class ToyExecutor(tune.LocalExecutor):
    """Scores a one-dimensional toy objective with its best point at x = 0.3."""

    def wait(self, pending, timeout):
        p = pending[0]
        x = p.task["x"]
        p.outcome = {"score": -(x - 0.3) ** 2, "scenarios": {}, "seconds": 0.0,
                     "engine": "toy"}
        return [p]


def test_the_optimizer_finds_a_known_optimum_in_few_trials(tmp_path):
    space = {"x": tune.Dim("x", 0.0, 1.0)}
    study = tune.open_study(url(tmp_path / "toy.db"), "toy", {"toy": 1}, seed=3)
    done = tune.optimize(study, 30, space, {}, lambda s: dict(s), ToyExecutor())
    assert done == 30 and len(complete(study)) == 30
    assert abs(study.best_trial.user_attrs["settings"]["x"] - 0.3) < 0.05


def test_a_one_dimensional_real_space_prefers_the_setting_that_reaches(tmp_path, cli):
    # run-tumble with active speed near 0 never gets anywhere; the tuner must move it up.
    code, out, err = cli("tune", "--controller", "run-tumble", "--trials", "8", "--space",
                         "active_speed=0.0:0.3", "--param", "interval=1.5", "--param",
                         "turn_rate_min=1.5", "--param", "turn_rate_max=1.9", *SMALL, "--duration",
                         "200", "--storage", url(tmp_path / "rt.db"), "--format", "json")
    assert code == 0, err
    doc = json.loads(out)
    assert list(doc["best"]["tuned"]) == ["active_speed"]
    assert doc["best"]["tuned"]["active_speed"] > 0.1
    assert doc["best"]["scenarios"]["angled-lamp"]["reached"] >= 4


def test_the_score_prefers_reaching_and_staying_then_arriving_sooner():
    def run(scen, arrival, retention):
        return {"scenario": scen, "arrival_s": arrival, "retention": retention}

    slow = [run("a", 300.0, 1.0)] * 2
    fast = [run("a", 30.0, 1.0)] * 2
    half = [run("a", 30.0, 1.0), run("a", None, None)]
    s_slow, _ = tune.score(slow, ["a"], 800.0)
    s_fast, _ = tune.score(fast, ["a"], 800.0)
    s_half, per = tune.score(half, ["a"], 800.0)
    assert s_fast > s_slow > s_half
    assert per["a"]["score"] == 0.5 and per["a"]["arrival_median_s"] == (30.0 + 800.0) / 2
    assert s_slow - s_fast == pytest.approx(-0.001 * 270.0 / 800.0)


# -- storage: resume, signals ---------------------------------------------------------------

def test_a_resumed_study_ends_with_exactly_the_requested_trials(tmp_path, cli):
    db = tmp_path / "s.db"
    base = ["tune", "--controller", "run-tumble", *SMALL, "--storage", url(db), "--study", "s"]
    assert cli(*base, "--trials", "3")[0] == 0
    assert len(complete(load(db, "s"))) == 3
    code, out, err = cli(*base, "--trials", "7")
    assert code == 0, err
    assert "7 complete trials (4 in this call" in out
    study = load(db, "s")
    trials = complete(study)
    assert sorted(t.number for t in trials) == list(range(7))  # none lost, none twice
    drawn = [tuple(sorted(t.params.items())) for t in trials]
    assert len(set(drawn)) == 7  # the resumed sampler did not re-propose the first points
    assert cli(*base, "--trials", "7")[0] == 0  # already there: nothing more runs
    assert len(load(db, "s").trials) == 7


def _wait_for_complete(db, n, proc, timeout=120.0):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        assert proc.poll() is None, "tune ended early"
        try:
            with sqlite3.connect(str(db)) as con:
                got = con.execute("select count(*) from trials where state = 'COMPLETE'"
                                  ).fetchone()[0]
        except sqlite3.Error:
            got = 0
        if got >= n:
            return
        time.sleep(0.05)
    raise AssertionError("no complete trial within %g s" % timeout)


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_a_signal_mid_trial_keeps_finished_trials_and_a_readable_study(tmp_path, sig, status):
    db = tmp_path / "term.db"
    argv = ["tune", "--controller", "extremum-seeking", "--scenario", "gaussian-orientation",
            "--seeds", "2", "--duration", "400", "--trials", "40", "--storage", url(db),
            "--study", "t"]
    with open(tmp_path / "out.txt", "w") as out:
        proc = subprocess.Popen(CLI + argv, stdout=out, stderr=subprocess.STDOUT)
        try:
            _wait_for_complete(db, 1, proc)
            proc.send_signal(sig)
            code = proc.wait(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    text = (tmp_path / "out.txt").read_text()
    assert code == status, text
    assert "interrupted" in text and "Traceback" not in text
    study = load(db, "t")
    kept = len(complete(study))
    assert 1 <= kept < 40
    assert "RUNNING" not in states(study)  # the trial cut short is recorded as failed
    # and the same command (fewer trials, to stay short) continues from there
    argv[argv.index("--trials") + 1] = str(kept + 1)
    assert subprocess.run(CLI + argv, capture_output=True).returncode == 0
    assert len(complete(load(db, "t"))) == kept + 1


# -- Dask ------------------------------------------------------------------------------------

def test_two_workers_on_a_local_cluster_give_a_valid_study(tmp_path, cli):
    pytest.importorskip("distributed")
    db = tmp_path / "w.db"
    code, out, err = cli("tune", "--controller", "braitenberg", *SMALL, "--trials", "4",
                         "--workers", "2", "--storage", url(db), "--format", "json")
    assert code == 0, err
    doc = json.loads(out)
    assert doc["trials_complete"] == 4 and doc["best"] is not None
    study = load(db, "braitenberg")
    assert states(study) == ["COMPLETE"] * 4
    assert all("scenarios" in t.user_attrs for t in study.trials)


def test_one_worker_and_a_seed_reproduce_the_best_settings(tmp_path, cli):
    pytest.importorskip("distributed")
    args = ["tune", "--controller", "learner", *SMALL, "--trials", "4", "--format", "json"]
    code, out, err = cli(*args, "--storage", url(tmp_path / "a.db"), "--workers", "1")
    assert code == 0, err
    first = json.loads(out)["best"]
    code, out, err = cli(*args, "--storage", url(tmp_path / "b.db"))
    assert code == 0, err
    second = json.loads(out)["best"]
    assert first["settings"] == second["settings"] and first["score"] == second["score"]
    assert first["trial"] == second["trial"]


@pytest.fixture
def dask_cluster(tmp_path):
    """A real ``dask scheduler`` and one ``dask worker``, separate processes on loopback."""
    pytest.importorskip("distributed")
    from distributed import Client

    with support.dask_cluster(tmp_path) as address:
        with Client(address, timeout=30) as client:
            client.wait_for_workers(1, timeout=60)
        yield address


def test_an_existing_cluster_runs_the_trials(tmp_path, cli, dask_cluster):
    assert dask_cluster.startswith("tcp://127.0.0.1:")
    db = tmp_path / "c.db"
    code, out, err = cli("tune", "--controller", "random-walk", *SMALL, "--trials", "3",
                         "--scheduler", dask_cluster, "--storage", url(db), "--format", "json")
    assert code == 0, err
    assert json.loads(out)["trials_complete"] == 3
    assert states(load(db, "random-walk")) == ["COMPLETE"] * 3


# -- --out -----------------------------------------------------------------------------------

def test_out_round_trips_through_sim_compare_and_run(tmp_path, cli):
    toml = tmp_path / "best.toml"
    code, out, err = cli("tune", "--controller", "learner:active-penalty", *SMALL, "--trials", "2",
                         "--storage", url(tmp_path / "o.db"), "--format", "json", "--out", toml)
    assert code == 0, err
    best = json.loads(out)["best"]["settings"]
    learner = dict((k, v) for k, v in best.items() if k in Params().to_dict())
    motion = dict((k, v) for k, v in best.items() if k in Motion().to_dict())
    assert learner["reward_rule"] == "active-penalty"
    assert best == controllers.get("learner:active-penalty").full_settings(best)

    from minitaxis.cli import compare_cmd, sim_cmd

    parser = build_parser()
    _, _, used = sim_cmd.plan(parser.parse_args(["sim", "--config", str(toml)] + SMALL))
    assert used["learner"] == learner and used["motion"] == motion
    assert used["interval_s"] == best["interval"]
    args = parser.parse_args(["compare", "--config", str(toml), "--controller",
                              "learner:active-penalty"] + SMALL)
    runs = compare_cmd.build(args)[0]
    job = runs[0]
    assert Params(**job.controller_settings).to_dict() == learner
    assert Motion(**job.motion_settings).to_dict() == motion and job.interval_s == best["interval"]

    from hal.emulated_serial import PtyDevice

    with PtyDevice() as dev:
        dev.stream([10.0 + i for i in range(200)], period_s=0.005, fmt="%.3f", repeat=True)
        code, _, err = cli("run", "--sensor", "serial:" + dev.port, "--drive", "none", "--steps",
                           "1", "--config", toml, "--checkpoint", tmp_path / "ck.json")
    assert code == 0, err
    saved = json.loads((tmp_path / "ck.json").read_text())["run"]
    assert saved["settings"] == learner and saved["motion"] == motion
    assert saved["interval"] == best["interval"]


def test_out_of_a_baseline_loads_in_compare(tmp_path, cli):
    toml = tmp_path / "es.toml"
    assert cli("tune", "--controller", "braitenberg", *SMALL, "--trials", "2", "--storage",
               url(tmp_path / "b.db"), "--out", toml)[0] == 0
    text = toml.read_text()
    assert '"braitenberg.gain" = ' in text
    from minitaxis.cli import compare_cmd

    args = build_parser().parse_args(["compare", "--config", str(toml), "--controller",
                                      "braitenberg"] + SMALL)
    run = compare_cmd.build(args)[0][0]
    from minitaxis.cli.options import load_config

    want = presets.from_params("braitenberg", load_config(str(toml)))
    assert sorted(want) == ["brake", "gain", "interval", "speed"]  # every setting it ran with
    assert run.controller_settings == want and run.interval_s == want["interval"]


# -- bad input -------------------------------------------------------------------------------

def _digest(path):
    return hashlib.sha256(path.read_bytes()).hexdigest()


@pytest.mark.parametrize("extra, word", [
    (["--controller", "nope"], "unknown controller 'nope'"),
    (["--space", "nope=0:1"], "unknown space name 'nope'"),
    (["--space", "active_speed=0.2:0.1"], "inverted"),
    (["--space", "active_speed=0.2:0.2"], "empty"),
    (["--space", "active_speed=0.2"], "malformed"),
    (["--space", "interval=0:2:log"], "log"),
    (["--seeds", "2"], "other seeds"),  # the study exists with --seeds 1
    (["--param", "moon.gain=2"], "'moon' is not a controller"),
    (["--trials", "0"], "--trials"),
    (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "exclude each other"),
    (["--out", "STORAGE"], "is the storage's database file"),  # it was written over the studies
    # a range on a fixed setting was dropped, a second range replaced the first: silently
    (["--space", "active_speed=0.1:0.2", "--param", "active_speed=0.15"],
     "searches a setting --param/--config fixes"),
    (["--space", "active_speed=0.1:0.2", "--space", "active_speed=0.1:0.3"], "given twice"),
    (["--config", "CONFIG", "--out", "CONFIG"], "is the --config file of this study"),
])
def test_bad_input_is_one_line_exit_2_and_leaves_the_study_untouched(tmp_path, cli, extra,
                                                                    word):
    db = tmp_path / "keep.db"
    base = ["tune", "--controller", "run-tumble", *SMALL, "--storage", url(db),
            "--study", "keep", "--trials", "2"]
    assert cli(*base)[0] == 0
    before = _digest(db)
    argv = base[:]
    if "--controller" in extra:
        argv[argv.index("--controller") + 1] = extra[1]
        extra = []
    if "--seeds" in extra:
        argv[argv.index("--seeds") + 1] = extra[1]
        extra = []
    if "--trials" in extra:
        argv[argv.index("--trials") + 1] = extra[1]
        extra = []
    config = tmp_path / "fixed.toml"
    config.write_text("turn_rate_max = 1.8\n")
    extra = [str(db) if a == "STORAGE" else str(config) if a == "CONFIG" else a for a in extra]
    code, out, err = cli(*argv, *extra)
    assert code == 2
    assert out == "" and len(err.strip().splitlines()) == 1 and word in err, err
    assert _digest(db) == before
    assert len(complete(load(db, "keep"))) == 2


@pytest.mark.parametrize("storage", ["nonsense", "sqlite:////no/such/dir/x.db",
                                     "nosuchdb://x/y"])
def test_a_bad_storage_url_is_one_line_exit_2(cli, storage):
    code, out, err = cli("tune", "--controller", "run-tumble", *SMALL, "--trials", "1",
                         "--storage", storage)
    assert code == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and repr(storage) in err, err


def test_every_controller_declares_a_space_within_the_robot_limits():
    from minitaxis.robot import MAX_ANGULAR_RAD_S, MAX_LINEAR_M_S

    for c in controllers.NAMES:
        space = tune.default_space(c)
        assert space, c
        for dim in space.values():
            assert dim.name in controllers.get(c).own_names()
            if dim.name.endswith("speed"):
                assert 0 <= dim.low < dim.high <= MAX_LINEAR_M_S
            if dim.name.startswith("turn_rate"):
                assert 0 <= dim.low < dim.high <= MAX_ANGULAR_RAD_S
        low = dict((d.name, d.low) for d in space.values())
        high = dict((d.name, d.high) for d in space.values())
        controllers.get(c).full_settings(low)  # both corners are valid settings
        controllers.get(c).full_settings(high)


def test_presets_layer_under_the_users_settings(tmp_path, cli):
    p = tmp_path / "p.toml"
    p.write_text('note = 1\n[learner]\nepsilon = 0.25\ninterval = 2.0\n'
                 '["extremum-seeking"]\ngain = 7.0\n')
    from minitaxis.cli import compare_cmd

    parser = build_parser()
    args = parser.parse_args(["compare", "--presets", str(p), "--controller", "learner",
                              "--controller", "extremum-seeking", "--param", "epsilon=0.05"]
                             + SMALL)
    runs, _, _, used = compare_cmd.build(args)
    learner = [r for r in runs if r.controller == "learner"][0]
    es = [r for r in runs if r.controller == "extremum-seeking"][0]
    assert learner.controller_settings == {"epsilon": 0.05} and learner.interval_s == 2.0
    assert es.controller_settings == {"gain": 7.0} and es.interval_s == 0.1
    assert used["preset_settings"]["learner"] == {"epsilon": 0.25, "interval": 2.0}
    args = parser.parse_args(["compare", "--presets", "none", "--controller", "learner"] + SMALL)
    assert compare_cmd.build(args)[0][0].interval_s == 1.5
    p.write_text("[learner]\nnope = 1\n")
    code, _, err = cli("compare", "--presets", p, *SMALL)
    assert code == 2 and "nope" in err and len(err.strip().splitlines()) == 1


def test_a_large_trial_runs_on_the_batch_engine_and_a_small_one_on_scalar():
    pytest.importorskip("numpy")
    specs = [("gaussian-orientation", {}), ("angled-lamp", {})]
    seeds = -(-tune.BATCH_MIN_RUNS // 10)  # 2 scenarios x 5 starts x seeds >= the threshold
    big = tune.make_task("learner", {}, specs, seeds, 100000, 20.0)
    assert big["engine"] == "batch"
    assert tune.make_task("learner", {}, specs, 1, 100000, 20.0)["engine"] == "scalar"
    assert all(c.batch is not None for c in controllers.CONTROLLERS)  # every one has a batch form
    for name in controllers.ALONE:
        assert tune.make_task(name, {}, specs, seeds, 100000, 20.0)["engine"] == "batch"
    out = tune.evaluate(big)
    assert out["engine"] == "batch"
    assert sum(s["runs"] for s in out["scenarios"].values()) == 10 * seeds


def test_the_shipped_presets_cover_every_controller_within_its_space():
    shipped = presets.load()
    assert sorted(shipped) == sorted(controllers.ALONE)  # the presets: the single robot's
    for c, table in shipped.items():
        space = tune.default_space(c)
        assert sorted(table) == sorted(space), c  # the protocol tuned exactly the space
        for name, value in table.items():
            assert space[name].low <= value <= space[name].high, (c, name)
        controllers.get(c).full_settings(table)  # and they are valid settings


def test_a_study_whose_room_file_changed_is_refused_not_continued(tmp_path):
    # The study recorded its rooms by path only: after the room file was edited (the lamp
    # ten times dimmer), the same command continued the study, its old and new trials
    # judged in two different rooms under one name.
    room = tmp_path / "room.toml"
    room.write_text((support.ROOT / "sim" / "data" / "rooms" / "random-starts.toml").read_text(
        encoding="utf-8"), encoding="utf-8")
    db = tmp_path / "r.db"
    argv = CLI + ["tune", "--controller", "random-walk", "--room", str(room), "--seeds", "1",
                  "--duration", "10", "--engine", "scalar", "--storage", url(db), "--study", "r"]

    def tune_cli(*extra):
        return subprocess.run(argv + list(extra), stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, cwd=str(tmp_path), timeout=120)

    assert tune_cli("--trials", "1").returncode == 0
    assert tune_cli("--trials", "2").returncode == 0  # unchanged: continued
    room.write_text(room.read_text().replace("amplitude = 40.0", "amplitude = 4.0"))
    before = _digest(db)
    proc = tune_cli("--trials", "3")
    assert proc.returncode == 2 and proc.stdout == ""
    assert proc.stderr.count("\n") == 1 and "made in another 'random-starts'" in proc.stderr
    assert _digest(db) == before and len(complete(load(db, "r"))) == 2


def test_a_study_made_before_rooms_were_recorded_is_refused_in_one_line(tmp_path):
    space = tune.default_space("random-walk")
    meta = tune.study_meta("random-walk", space, [("angled-lamp", {})], 1, 100000, 10.0, {})
    old = dict((k, v) for k, v in meta.items() if k != "room_contents")
    tune.open_study(url(tmp_path / "o.db"), "o", old, 100000)
    with pytest.raises(tune.StudyMismatch) as e:
        tune.open_study(url(tmp_path / "o.db"), "o", meta, 100000)
    assert "made before a study recorded what its rooms hold" in str(e.value)


@pytest.mark.parametrize("seed", ["0", "99999", "-100", "99990"])
def test_a_tuning_seed_below_the_tuning_range_is_refused_on_every_way_in(tmp_path, cli, seed):
    # tune --seed 0 tuned on compare's, sim's and the held-out suite's own seeds (they all
    # start at 0): the tuning suite refused it, tune and the API did not.
    db = tmp_path / "t.db"
    status, out, err = cli("tune", *SMALL, "--trials", "1", "--seed", seed,
                           "--storage", url(db))
    assert status == 2 and out == "" and err.count("\n") == 1, err
    assert "--seed %s is invalid: expected a tuning seed from 100000" % seed in err
    assert not db.exists()
    specs = [("angled-lamp", {})]
    for call in (lambda: tune.make_task("run-tumble", {}, specs, 1, int(seed), 10.0),
                 lambda: tune.simulate("run-tumble", {}, specs, 1, int(seed), 5.0),
                 lambda: tune.plan_trial("run-tumble", {}, specs, 1, int(seed), 5.0),
                 lambda: tune.study_meta("run-tumble", tune.default_space("run-tumble"), specs,
                                         1, int(seed), 10.0, {})):
        with pytest.raises(BadParameter, match="seed=%s is invalid" % seed):
            call()
    assert tune.check_seed(tune.DEFAULT_SEED) == tune.DEFAULT_SEED


def test_a_heldout_room_or_a_copy_or_link_of_one_is_refused_as_a_tuning_room(tmp_path, cli):
    # tune --room sim/data/rooms/heldout/corner.toml tuned on the held-out suite's room.
    import os
    import shutil

    from sim.tune import heldout

    corner = os.path.join(heldout.HELDOUT_DIR, "corner.toml")
    copy = tmp_path / "mine.toml"  # the same world under another file and name
    copy.write_text(open(corner).read().replace('name = "heldout-corner"', 'name = "mine"'))
    link = tmp_path / "link.toml"
    os.symlink(os.path.join(heldout.HELDOUT_DIR, "decoy-dim.toml"), str(link))
    shutil.copy(corner, str(tmp_path / "renamed.toml"))
    db = tmp_path / "t.db"
    for path, which in ((corner, "heldout/corner.toml"), (copy, "a copy of heldout/corner.toml"),
                        (link, "heldout/decoy-dim.toml"),
                        (tmp_path / "renamed.toml", "named 'heldout-corner'")):
        status, out, err = cli("tune", "--room", path, "--seeds", "1", "--duration", "20",
                               "--trials", "1", "--storage", url(db))
        assert status == 2 and out == "" and err.count("\n") == 1, err
        assert "--room %r is a held-out room (%s)" % (str(path), which) in err, err
        assert "shares no room with tuning" in err
        assert not db.exists()
        with pytest.raises(BadParameter, match="room=.* is a held-out room"):
            tune.make_task("run-tumble", {}, [("r", {"room": str(path)})], 1, 100000, 10.0)
        with pytest.raises(BadParameter, match="is a held-out room"):
            tune.simulate("run-tumble", {}, [("r", {"room": str(path)})], 1, 100000, 5.0)
    # a room of its own (the tuning suite's) is tuned on
    own = os.path.join(os.path.dirname(heldout.HELDOUT_DIR), "tuning", "beam.toml")
    assert tune.make_task("run-tumble", {}, [("beam", {"room": own})], 1, 100000, 10.0)
