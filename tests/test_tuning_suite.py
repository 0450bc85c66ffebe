"""The tuning suite and the held-out suite: the suite file is checked as the
options are, it holds random starts, sensor noise and a decoy, and it shares no room, seed or
start with the held-out suite; the protocol gives every controller the same ``tune`` budget;
the held-out tool's dominance verdict is the one it documents."""

import importlib.util
import os

import pytest

from minitaxis import controllers
from minitaxis.errors import BadParameter
from sim import rooms
from sim.tune import starts as tune_starts
from sim.tune import heldout as heldout_mod
from sim.tune import suite as suites
from sim.tune.dominance import dominated

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SUITE = os.path.join(ROOT, "sim", "data", "tuning-suite.toml")


def tool(name):
    spec = importlib.util.spec_from_file_location(name, os.path.join(ROOT, "tools", name + ".py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def write(tmp_path, text, name="suite.toml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


GOOD = 'rooms = ["%s"]\ntrials = 3\nseeds = 1\n' % rooms.shipped("decoy-window")


def test_the_shipped_suite_tunes_on_random_starts_noise_and_a_decoy():
    s = suites.load(SUITE)
    built = [rooms.load(p) for p in s["rooms"]]
    assert s["objective"] == "arrival" and s["starts"] == "random"
    assert all(r.random_starts for r in built)
    assert any(r.decoys for r in built)
    assert all(r.sensor_model.noise_sd > 0 or r.sensor_model.shot_noise > 0 for r in built)


def test_the_tuning_suite_shares_no_room_seed_or_start_with_the_heldout_suite():
    s = suites.load(SUITE)
    heldout = tool("heldout")
    held = [rooms.load(p) for p in heldout.rooms()]
    assert len(held) >= 9
    assert not {os.path.realpath(p) for p in s["rooms"]} & {os.path.realpath(p)
                                                             for p in heldout.rooms()}
    assert not set(s["names"]) & {r.name for r in held}
    # seeds: the held-out runs use 0 .. 5*40-1, tuning starts at 100000
    assert s["seed"] >= suites.DEFAULT_SEED > 5 * heldout.SEEDS
    # starts: tuning draws on its own stream, so even at one seed the poses differ
    for r in held[:3]:
        assert tune_starts.pose(r, 7) != r.start(0, 7)


@pytest.mark.parametrize("text, expected", [
    (GOOD + "min_reach = 1.2\n", "min_reach=1.2 is invalid"),
    (GOOD + "min_retention = -0.5\n", "min_retention=-0.5 is invalid"),
    (GOOD + 'objective = "fast"\n', "objective 'fast' is unknown"),
    (GOOD + 'starts = "mine"\n', "starts='mine' is unknown"),
    (GOOD + "seed = 0\n", "seed=0 is invalid"),
    (GOOD + "duration = 0\n", "duration=0 is invalid"),
    (GOOD + "colour = 1\n", "unknown key 'colour'"),
    (GOOD + "validation_seed = 100003\n", "overlap the trials' seeds 100000 to 100004"),
    (GOOD + "top = 0\n", "top=0 is invalid"),
    (GOOD + "validation_seeds = 1001\n", "validation_seeds=1001 is invalid"),
    (GOOD.replace("trials = 3", "trials = 0"), "trials=0 is invalid"),
    (GOOD.replace("seeds = 1", "seeds = true"), "seeds=True is invalid"),
    ('rooms = []\ntrials = 1\nseeds = 1\n', "rooms=[] is invalid"),
    ('trials = 1\nseeds = 1\n', "has no rooms"),
    ('rooms = ["%s"]\ntrials = 1\nseeds = 1\n' % os.path.join(rooms.ROOMS_DIR, "heldout",
                                                               "corner.toml"),
     "is a held-out room"),
    ('rooms = ["missing.toml"]\ntrials = 1\nseeds = 1\n', "missing.toml"),
])
def test_a_bad_suite_is_one_line_naming_the_key(tmp_path, text, expected):
    with pytest.raises(BadParameter) as e:
        suites.load(write(tmp_path, text))
    assert expected in str(e.value) and "\n" not in str(e.value), str(e.value)


def test_every_controller_gets_the_same_tune_command_but_its_name():
    tune_all = tool("tune_all")
    s = suites.load(SUITE)
    argvs = [tune_all.tune_argv(c, s, "sqlite:///x.db") for c in controllers.NAMES]
    for argv, c in zip(argvs, controllers.NAMES):
        assert argv.count(c) == 2  # --controller C --study C
    blank = [[a for a in argv if a not in controllers.NAMES] for argv in argvs]
    assert all(b == blank[0] for b in blank)
    assert blank[0].count("--room") == len(s["rooms"])
    assert ["--min-reach", "0.95"] == blank[0][blank[0].index("--min-reach"):][:2]


def test_the_protocol_writes_presets_that_say_their_budget(tmp_path):
    tune_all = tool("tune_all")
    suite = write(tmp_path, GOOD.replace("trials = 3", "trials = 2"))
    out = tmp_path / "p.toml"
    assert tune_all.main(["--suite", suite, "--controller", "run-tumble", "--seeds", "1",
                          "--storage", "sqlite:///%s" % (tmp_path / "t.db"),
                          "--presets", str(out)]) == 0
    text = out.read_text()
    assert "A SMALLER BUDGET" in text and 'objective = "arrival"' in text
    assert "[run-tumble]" in text and "Validation (the 5 best trials and the code defaults on "
    "40 fresh runs each, seeds 200000+) chose: run-tumble " in text
    # the validation's candidates: the best trials and the code defaults' trial
    db = "sqlite:///%s" % (tmp_path / "t.db")
    assert sorted(c[0] for c in tune_all.candidates(db, "run-tumble", 2)) == [
        "code defaults (trial 0)", "trial 1"]
    for _, settings, tuned in tune_all.candidates(db, "run-tumble", 2):
        assert tuned == dict((k, settings[k]) for k in tuned)  # as the trial ran them
        assert settings.get("turn_rate_min", 0) <= settings.get("turn_rate_max", 2)
    top = [c[0] for c in tune_all.candidates(db, "run-tumble", 1)]
    assert "code defaults (trial 0)" in top and len(top) in (1, 2)
    from sim import presets

    assert set(presets.load(str(out))) == {"run-tumble"}
    # a study holding more trials than a later run's budget: refused before any work, in
    # one line (tune would run none, and the presets would come from the larger budget)
    proc = run_tool("tune_all", "--suite", suite, "--controller", "run-tumble", "--seeds",
                    "1", "--trials", "1", "--storage", db, "--presets", str(tmp_path / "q.toml"))
    assert proc.returncode == 2 and proc.stderr.count("\n") == 1, proc.stderr
    assert "holds 2 complete trials, more than the 1 of this run's budget" in proc.stderr
    assert not (tmp_path / "q.toml").exists()


def test_the_code_defaults_are_a_candidate_when_their_trial_did_not_complete(tmp_path):
    """A study stopped in its first batch has no complete code-defaults trial; the
    validation still compares with the code defaults (else: no candidate to judge by)."""
    import optuna

    from minitaxis import controllers as registry

    db = "sqlite:///%s" % (tmp_path / "t.db")
    study = optuna.create_study(study_name="run-tumble", storage=db)
    settings = dict(registry.get("run-tumble").full_settings(), active_speed=0.2)
    study.add_trial(optuna.trial.create_trial(
        params={"active_speed": 0.2},
        distributions={"active_speed": optuna.distributions.FloatDistribution(0.05, 0.3)},
        value=50.0, user_attrs={"settings": settings}))
    got = tool("tune_all").candidates(db, "run-tumble", 5)
    assert [c[0] for c in got] == ["trial 0", "code defaults"]
    full = registry.get("run-tumble").full_settings()
    assert got[1][1] == full and got[1][2] and all(full[k] == v for k, v in got[1][2].items())


def _summary(reached, lo, hi, retention=1.0):
    return {"reached": reached, "arrival_ci_s": [lo, hi], "retention_median": retention,
            "retention_ci": [retention - 0.01, retention]}


def test_a_preset_is_dominated_only_when_the_defaults_reach_as_often_and_arrive_sooner():
    s = _summary
    assert dominated(s(200, 150, 170), s(200, 40, 50))
    assert not dominated(s(200, 150, 170), s(199, 40, 50))  # reaches less often
    assert not dominated(s(200, 45, 170), s(200, 40, 50))   # intervals overlap
    assert not dominated(s(10, None, None), s(50, 400, None))  # may never arrive
    assert dominated(s(10, None, None), s(150, 300, 420))
    # faster but it does not stay (Braitenberg's code defaults): not dominating
    assert not dominated(s(200, 66, 74), s(200, 15, 17, retention=0.07))
    assert tool("heldout").dominated is dominated  # the held-out check is the same rule


def test_the_validation_passes_over_a_candidate_its_code_defaults_dominate():
    """The best-ranked trial loses to the defaults in one room: the next one is the preset;
    when every trial is dominated, the code defaults are."""
    choose = tool("tune_all").choose
    s = _summary
    defaults = {"a": s(40, 20, 30), "b": s(30, 50, 70)}
    fast = {"a": s(40, 60, 80), "b": s(30, 55, 65)}    # slower in a beyond both intervals
    slow = {"a": s(40, 25, 35), "b": s(35, 80, 120)}  # reaches b more often: not dominated
    scored = [((0, 10.0), "trial 3", {}, {"summaries": fast}),
              ((0, 30.0), "code defaults (trial 0)", {}, {"summaries": defaults}),
              ((0, 20.0), "trial 7", {}, {"summaries": slow})]
    best, beaten = choose(scored)
    assert best[1] == "trial 7"
    assert beaten == {"trial 3": ["a"], "trial 7": [], "code defaults (trial 0)": []}
    best, _ = choose([scored[0], scored[1]])
    assert best[1] == "code defaults (trial 0)"


def test_a_preset_holds_the_values_its_trial_ran_not_the_samplers_raw_draws(tmp_path):
    """A drawn turn_rate_min above turn_rate_max runs swapped; the preset must say so (a
    preset of the raw draws is refused by every command that loads it)."""
    optuna = pytest.importorskip("optuna")
    from sim import tune

    tune_all = tool("tune_all")
    db = "sqlite:///%s" % (tmp_path / "s.db")
    study = optuna.create_study(study_name="run-tumble", storage=db, direction="minimize")
    space = {n: tune.Dim(n, 0.3, 1.9) for n in ("turn_rate_min", "turn_rate_max")}
    study.enqueue_trial({"turn_rate_min": 1.6, "turn_rate_max": 1.3})
    trial = study.ask()
    settings = tune.trial_settings(space, {}, trial)
    trial.set_user_attr("settings", settings)
    study.tell(trial, 10.0)
    (label, ran, tuned), defaults = tune_all.candidates(db, "run-tumble", 1)
    assert tuned == {"turn_rate_min": 1.3, "turn_rate_max": 1.6} == ran
    assert defaults[0] == "code defaults"  # no code-defaults trial in this study: added


def run_tool(name, *argv, cwd=None):
    import subprocess
    import sys

    return subprocess.run([sys.executable, os.path.join(ROOT, "tools", name + ".py")]
                          + [str(a) for a in argv], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, text=True, cwd=cwd or ROOT, timeout=120)


def test_heldout_refuses_a_bad_input_or_output_in_one_line_before_any_run(tmp_path):
    # A malformed or missing --defaults-from, a --json that is a directory or a FIFO and a
    # missing --presets were tracebacks (or a hang), and only after the whole held-out suite
    # had run: now each is one line and exit 2 before the first run.
    import json

    heldout = tool("heldout")
    bad = write(tmp_path, "{bad", "bad.json")
    keys = write(tmp_path, '{"command": 1}', "keys.json")
    other = write(tmp_path, json.dumps({"command": heldout.shown_command(heldout.compare_argv(
        heldout.rooms(), 1, "batch", "none")), "summary": {}, "seconds": 1.0}), "other.json")
    empty = write(tmp_path, json.dumps({"command": heldout.shown_command(heldout.compare_argv(
        heldout.rooms(), 1, "batch", "none")), "summary": {}, "seconds": 1.0}), "empty.json")
    (tmp_path / "dir").mkdir()
    os.mkfifo(str(tmp_path / "fifo"))
    cases = [
        (["--defaults", "--defaults-from", bad], "is not valid JSON"),
        (["--defaults", "--defaults-from", empty],
         "summary['heldout-additive-high']['learner'] is missing"),
        (["--defaults", "--defaults-from", tmp_path / "missing.json"], "No such file"),
        (["--defaults", "--defaults-from", keys], "has no summary and seconds"),
        (["--defaults", "--defaults-from", tmp_path / "fifo"], "not a regular file"),
        (["--seeds", "2", "--defaults", "--defaults-from", other],
         "'--seeds 1' where this one has '--seeds 2'"),
        (["--json", tmp_path / "dir"], "is a directory"),
        (["--json", tmp_path / "fifo"], "is a FIFO"),
        (["--json", heldout.rooms()[0]], "is a held-out room file of this suite"),
        (["--json", os.path.join(ROOT, "sim", "data", "presets.toml")],
         "is the --presets file of this suite"),
        (["--presets", tmp_path / "missing.toml"], "cannot read presets"),
        (["--bootstrap", "0"], "--bootstrap '0' is out of range"),
    ]
    for argv, expected in cases:
        proc = run_tool("heldout", "--seeds", "1", *argv)
        assert proc.returncode == 2, (argv, proc.stderr)
        assert expected in proc.stderr and proc.stderr.count("\n") == 1, (argv, proc.stderr)
        assert "Traceback" not in proc.stderr and proc.stdout == "", argv
    proc = run_tool("heldout", "--defaults-from", other)
    assert proc.returncode == 2 and "--defaults-from needs --defaults" in proc.stderr


def test_a_heldout_room_under_another_name_file_or_starts_is_still_held_out(tmp_path):
    # The suite refused a held-out room by its directory or its name only: a copy renamed
    # (name = "corner-copy") with other starts tuned on the held-out world.
    corner = os.path.join(heldout_mod.HELDOUT_DIR, "corner.toml")
    text = open(corner, encoding="utf-8").read()
    copy = text.replace('name = "heldout-corner"', 'name = "corner-copy"').replace(
        "max_distance = 6.0", "max_distance = 5.0")
    assert copy != text and "heldout-" not in copy.split("description")[0]
    write(tmp_path, copy, "corner-copy.toml")
    os.symlink(corner, str(tmp_path / "link.toml"))
    for room in ("corner-copy.toml", "link.toml"):
        with pytest.raises(BadParameter) as e:
            suites.load(write(tmp_path, 'rooms = ["%s"]\ntrials = 1\nseeds = 1\n' % room))
        assert "is a held-out room" in str(e.value) and room in str(e.value)
    # a world of its own is not held out
    own = copy.replace("x = 1.0\ny = 1.0", "x = 2.0\ny = 2.0")
    write(tmp_path, own, "own.toml")
    assert suites.load(write(tmp_path, 'rooms = ["own.toml"]\ntrials = 1\nseeds = 1\n'))[
        "names"] == ["corner-copy"]


def test_tune_all_refuses_a_bad_option_or_output_in_one_line_before_any_study(tmp_path):
    # Usage errors exited 1; a --presets directory or a --json FIFO was a traceback (or a
    # hang) after every study had run; --presets or --json on the storage's file replaced
    # the studies; an in-memory storage lost them before the validation (a traceback); a
    # team-only controller failed inside its tune process.
    suite = write(tmp_path, GOOD.replace("trials = 3", "trials = 1"))
    db = tmp_path / "t.db"
    storage = "sqlite:///%s" % db
    (tmp_path / "dir").mkdir()
    os.mkfifo(str(tmp_path / "fifo"))
    os.symlink(str(db), str(tmp_path / "db-link"))
    presets = tmp_path / "p.toml"
    base = ["--suite", suite, "--controller", "random-walk", "--storage", storage]
    cases = [
        (["--presets", tmp_path / "dir"], "--presets %r is a directory" % str(tmp_path / "dir")),
        (["--presets", presets, "--json", tmp_path / "fifo"], "is a FIFO"),
        (["--presets", presets, "--json", presets], "--presets and --json are the same file"),
        (["--presets", db], "--presets and --storage are the same file"),
        (["--presets", presets, "--json", tmp_path / "db-link"],
         "--json and --storage are the same file"),
        (["--presets", presets, "--storage", "sqlite:///:memory:"], "is in memory"),
        (["--presets", presets, "--storage", "tune.db"], "expected a database URL"),
        (["--presets", presets, "--controller", "beeclust"], "runs only in a team"),
        (["--presets", presets, "--jobs", "0"], "--jobs 0 is invalid"),
        (["--presets", presets, "--trials", "0"], "trials=0 is invalid"),
        (["--presets", presets, "--suite", tmp_path / "dir"], "is not a regular file"),
        (["--presets", suite], "--presets and --suite are the same file"),
        (["--presets", rooms.shipped("decoy-window")], "--presets and a room of the suite"),
    ]
    for argv, expected in cases:
        proc = run_tool("tune_all", *(base + argv))
        assert proc.returncode == 2, (argv, proc.stderr)
        assert expected in proc.stderr and proc.stderr.count("\n") == 1, (argv, proc.stderr)
        assert "Traceback" not in proc.stderr, argv
        assert not presets.exists(), argv
    assert suites.load(suite)["trials"] == 1  # the suite file as it was
    import optuna

    if db.exists():  # opened by the storage check at most: no study in it
        assert optuna.study.get_all_study_names(storage) == []


def test_tune_all_writes_the_shipped_presets_only_with_the_suites_own_protocol(tmp_path):
    # tune_all --trials 5 (no --presets) wrote a "SMALLER BUDGET" presets file over the
    # shipped sim/data/presets.toml, the presets compare runs by default.
    from sim import presets

    before = open(presets.PRESETS_PATH, "rb").read()
    db = tmp_path / "t.db"
    storage = ["--storage", "sqlite:///%s" % db]
    suite = write(tmp_path, GOOD)
    link = tmp_path / "presets-link.toml"
    os.symlink(presets.PRESETS_PATH, str(link))
    shipped = suites.load(SUITE)
    for argv, named in [(["--trials", "2"], "--trials 2"), (["--seeds", "1"], "--seeds 1"),
                        (["--engine", "batch" if shipped["engine"] == "scalar" else "scalar"],
                         "--engine"),
                        (["--controller", "run-tumble"], "--controller run-tumble"),
                        (["--suite", suite], "--suite %s" % suite),
                        (["--presets", str(link), "--trials", "2"], "--trials 2")]:
        proc = run_tool("tune_all", *(storage + argv))
        assert proc.returncode == 2, (argv, proc.stderr)
        assert proc.stderr.count("\n") == 1 and named in proc.stderr, proc.stderr
        assert "would write the shipped presets" in proc.stderr
        assert "expected --presets PATH" in proc.stderr
        assert not db.exists()
    assert open(presets.PRESETS_PATH, "rb").read() == before
    # the suite's own budget, given as such, is the protocol
    tune_all = tool("tune_all")
    args = tune_all.build_parser().parse_args(["--trials", str(shipped["trials"]),
                                               "--seeds", str(shipped["seeds"])])
    tune_all.check_shipped(args, shipped)
