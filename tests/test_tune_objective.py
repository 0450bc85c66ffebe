"""The tuning objective that values arriving: ``arrival`` subject to reach and
retention bounds through Optuna's constraints, infeasible trials ranked by how far they miss,
the bounds checked on every way in and recorded in the study, repeatable ``--room``, and
random tuning starts that are never an evaluation's."""

import json
import math

import pytest

optuna = pytest.importorskip("optuna")

from minitaxis.errors import BadParameter  # noqa: E402
from sim import rooms, scenarios, tune  # noqa: E402
from sim.compare import plan  # noqa: E402
from sim.tune import starts as tune_starts  # noqa: E402

SMALL = ["--seeds", "1", "--duration", "40", "--trials", "2"]


def url(path):
    return "sqlite:///" + str(path)


def run(scen, arrival, retention):
    return {"scenario": scen, "arrival_s": arrival, "retention": retention}


# -- the objective ----------------------------------------------------------------------

def test_arrival_is_the_mean_arrival_median_and_its_constraints_say_how_far_it_misses():
    results = ([run("a", 100.0, 0.95)] * 19 + [run("a", None, None)]
               + [run("b", 300.0, 0.5)] * 10 + [run("b", None, None)] * 10)
    out = tune.judge(results, ["a", "b"], 800.0)
    # a: median of 19 x 100 s and one 800 s; b: half never arrived, median (300 + 800) / 2
    assert out["value"] == pytest.approx((100.0 + 550.0) / 2)
    c = out["constraints"]
    assert c["reach:a"] == pytest.approx(0.95 - 0.95) and c["reach:b"] == pytest.approx(0.45)
    assert c["retention:a"] == pytest.approx(0.9 - 0.95)
    assert c["retention:b"] == pytest.approx(0.4)
    assert out["violation"] == pytest.approx(0.85)
    # reach-retention keeps the old score, and has no constraints unless asked
    old = tune.judge(results, ["a", "b"], 800.0, "reach-retention")
    assert old["value"] == tune.score(results, ["a", "b"], 800.0)[0]
    assert old["constraints"] == {} and old["violation"] == 0
    bounded = tune.judge(results, ["a", "b"], 800.0, "reach-retention", min_reach=0.9)
    assert sorted(bounded["constraints"]) == ["reach:a", "reach:b"]


def test_arriving_sooner_now_counts_at_the_same_reach_and_retention():
    slow = [run("a", 300.0, 1.0)] * 20
    fast = [run("a", 150.0, 1.0)] * 20
    s_slow, s_fast = (tune.judge(r, ["a"], 800.0) for r in (slow, fast))
    assert s_slow["violation"] == s_fast["violation"] == 0
    assert s_fast["value"] == 150.0 and s_slow["value"] == 300.0
    # the old score tells them apart only in the fourth decimal
    old = [tune.score(r, ["a"], 800.0)[0] for r in (slow, fast)]
    assert 0 < old[1] - old[0] < 0.001


def test_every_feasible_trial_ranks_before_any_infeasible_one_then_by_how_far_it_misses():
    trials = [("fast but loses the zone", 20.0, 0.4), ("slow", 300.0, 0.0),
              ("sooner", 150.0, 0.0), ("misses a little", 30.0, 0.05)]
    ranked = sorted(trials, key=lambda t: tune.rank_key("minimize", t[1], t[2]))
    assert [t[0] for t in ranked] == ["sooner", "slow", "misses a little",
                                      "fast but loses the zone"]
    assert tune.rank_key("maximize", 0.9, 0.0) < tune.rank_key("maximize", 0.5, 0.0)


@pytest.mark.parametrize("kwargs, expected", [
    (dict(min_reach=1.5), "min_reach=1.5 is invalid"),
    (dict(min_reach=-0.1), "min_reach=-0.1 is invalid"),
    (dict(min_retention=float("nan")), "min_retention=nan is invalid"),
    (dict(min_retention=True), "min_retention=True is invalid"),
    (dict(min_reach="0.5"), "min_reach='0.5' is invalid"),
    (dict(objective="fastest"), "objective 'fastest' is unknown"),
])
def test_the_api_refuses_bad_bounds_in_one_line(kwargs, expected):
    with pytest.raises(BadParameter) as e:
        tune.check_objective(**kwargs)
    assert expected in str(e.value) and "\n" not in str(e.value)
    scen = [("angled-lamp", {})]
    with pytest.raises(BadParameter):
        tune.make_task("run-tumble", {}, scen, 1, 0, 10.0, **kwargs)
    with pytest.raises(BadParameter):
        tune.study_meta("run-tumble", tune.default_space("run-tumble"), scen, 1, 0, 10.0, {},
                        **kwargs)


def test_a_bound_is_checked_as_every_number_is():
    # the bounds had their own check: a numpy float32 share was refused, unlike every other
    # setting (minitaxis.setting.check_number takes numpy scalars)
    np = pytest.importorskip("numpy")
    assert tune.check_objective("arrival", np.float32(0.5), np.float64(0.25)) == (
        "arrival", 0.5, 0.25)
    for bad in (np.float64("nan"), np.bool_(True), 10 ** 400, float("inf")):
        with pytest.raises(BadParameter, match="is invalid: expected a share from 0 to 1"):
            tune.check_objective("arrival", bad)


def test_the_defaults_are_the_documented_ones():
    assert tune.check_objective() == ("arrival", 0.95, 0.9)
    assert tune.check_objective("reach-retention") == ("reach-retention", 0.0, 0.0)
    assert tune.check_objective("arrival", 0, 1) == ("arrival", 0.0, 1.0)


# -- the study: Optuna's constraints ------------------------------------------------------

class ConstrainedToy(tune.LocalExecutor):
    """Minimise x subject to x >= 0.6 (a constraint 0.6 - x <= 0): the optimum is 0.6."""

    def wait(self, pending, timeout):
        p = pending[0]
        x = p.task["x"]
        p.outcome = {"score": x, "constraints": {"reach:toy": 0.6 - x}, "scenarios": {},
                     "seconds": 0.0, "engine": "toy"}
        return [p]


def test_the_sampler_and_the_best_trial_honour_the_constraints(tmp_path):
    space = {"x": tune.Dim("x", 0.0, 1.0)}
    meta = {"toy": 1, "direction": "minimize"}
    study = tune.open_study(url(tmp_path / "toy.db"), "toy", meta, seed=5)
    assert study.direction.name == "MINIMIZE"
    tune.optimize(study, 40, space, {}, lambda s: dict(s), ConstrainedToy())
    best, settings = tune.best_settings(study)
    assert tune.violation(best) == 0 and 0.6 <= settings["x"] < 0.66, settings
    # the constraints are Optuna's (stored with each trial), so TPE ranks by them too
    stored = optuna.load_study(study_name="toy", storage=url(tmp_path / "toy.db"))
    assert all(t.constraints == {"reach:toy": pytest.approx(0.6 - t.params["x"])}
               for t in stored.trials)
    # and TPE proposes by them: without the constraint it would head for x = 0
    class Free(ConstrainedToy):
        def wait(self, pending, timeout):
            (p,) = super().wait(pending, timeout)
            del p.outcome["constraints"]
            return [p]

    free = tune.open_study(url(tmp_path / "free.db"), "free", meta, seed=5)
    tune.optimize(free, 40, space, {}, lambda s: dict(s), Free())
    late = [sum(t.params["x"] >= 0.6 for t in s.trials[20:]) for s in (stored, free)]
    assert late[0] >= 10 and late[1] <= 3, late


def test_with_no_feasible_trial_the_best_is_the_one_that_misses_least(tmp_path):
    class Never(ConstrainedToy):
        def wait(self, pending, timeout):
            (p,) = super().wait(pending, timeout)
            p.outcome["constraints"] = {"reach:toy": 2.0 - p.task["x"]}  # x <= 1 < 2
            return [p]

    study = tune.open_study(url(tmp_path / "never.db"), "never",
                            {"toy": 1, "direction": "minimize"}, seed=1)
    tune.optimize(study, 12, {"x": tune.Dim("x", 0.0, 1.0)}, {}, lambda s: dict(s), Never())
    best = tune.best_trial(study)
    assert tune.violation(best) == min(tune.violation(t) for t in tune.complete_trials(study))
    assert best.params["x"] == max(t.params["x"] for t in tune.complete_trials(study))


# -- the command ----------------------------------------------------------------------------

def test_the_objective_and_its_bounds_are_recorded_and_the_same_command_continues(tmp_path,
                                                                                  cli):
    db = url(tmp_path / "t.db")
    base = ["tune", "--controller", "run-tumble", "--scenario", "angled-lamp", *SMALL,
            "--storage", db, "--format", "json", "--min-reach", "0.8"]
    code, out, err = cli(*base)
    assert code == 0, err
    doc = json.loads(out)
    meta = doc["study_settings"]
    assert (meta["objective"], meta["direction"], meta["min_reach"], meta["min_retention"],
            meta["starts"]) == ("arrival", "minimize", 0.8, 0.9, "random")
    assert doc["best"]["objective"] == "arrival" and set(doc["best"]["constraints"]) == {
        "reach:angled-lamp", "retention:angled-lamp"}
    code, out, err = cli(*base[:-1], "0.8", "--trials", "3")
    assert code == 0 and json.loads(out)["trials_complete"] == 3, err
    for other, name in ((["--min-reach", "0.9"], "min_reach"),
                        (["--min-retention", "0.5"], "min_retention"),
                        (["--objective", "reach-retention"], "objective"),
                        (["--starts", "listed"], "starts")):
        argv = base[:-2] + ["--min-reach", "0.8"] + other if other[0] != "--min-reach" \
            else base[:-2] + other
        code, out, err = cli(*argv)
        assert code == 2 and name in err and len(err.strip().splitlines()) == 1, err
    study = optuna.load_study(study_name="run-tumble", storage=db)
    assert len(tune.complete_trials(study)) == 3


@pytest.mark.parametrize("option, value, expected", [
    ("--min-reach", "1.01", "--min-reach 1.01 is invalid: expected a share from 0 to 1"),
    ("--min-reach", "-0", None),
    ("--min-retention", "nan", "--min-retention nan is invalid"),
    ("--min-retention", "lots", "--min-retention 'lots' is invalid"),
    ("--objective", "speed", "--objective 'speed' is unknown"),
    ("--starts", "anywhere", "--starts 'anywhere' is unknown"),
])
def test_bad_bounds_on_the_command_line_are_one_line_exit_2_nothing_touched(tmp_path, cli,
                                                                           option, value,
                                                                           expected):
    db = tmp_path / "t.db"
    code, out, err = cli("tune", "--scenario", "angled-lamp", *SMALL, "--storage", url(db),
                         option, value)
    if expected is None:  # -0 is a share
        assert code == 0, err
        return
    assert code == 2 and expected in err and len(err.strip().splitlines()) == 1, err
    assert out == "" and not db.exists()


def test_tune_takes_several_rooms_and_judges_each(tmp_path, cli):
    code, out, err = cli("tune", "--controller", "run-tumble", "--room",
                         rooms.shipped("decoy-window"), "--room", rooms.shipped("random-starts"),
                         *SMALL, "--storage", url(tmp_path / "r.db"), "--format", "json")
    assert code == 0, err
    doc = json.loads(out)
    names = [n for n, _ in doc["study_settings"]["scenarios"]]
    assert len(names) == 2 and set(doc["best"]["scenarios"]) == set(names)
    assert len(doc["best"]["constraints"]) == 4


# -- random tuning starts -------------------------------------------------------------------

def _eval_and_tune_poses(name, seeds=4):
    scen = {name: scenarios.scenario(name)}
    jobs = plan(["run-tumble"], scen, seeds, seed=0, duration=10.0)
    evaluation = [j.pose(scen[name]) for j in jobs]
    tuning = [j.pose(scen[name]) for j in tune_starts.place(jobs, scen)]
    return scen[name], evaluation, tuning


@pytest.mark.parametrize("name", ["gaussian-orientation", "angled-lamp"])
def test_tuning_never_starts_where_an_evaluation_does(name):
    room, evaluation, tuning = _eval_and_tune_poses(name)
    assert not set(evaluation) & set(tuning)
    ring = tune_starts.ring(room)
    dists = [math.hypot(x - room.peak[0], y - room.peak[1]) for x, y, _ in room.starts]
    assert ring.min_distance == pytest.approx(0.5 * min(dists))
    assert ring.max_distance == pytest.approx(max(dists))
    for x, y, h in tuning:
        d = math.hypot(x - room.peak[0], y - room.peak[1])
        assert ring.min_distance <= d <= ring.max_distance + 1e-9 and -180 <= h < 180
        if room.arena is not None:
            assert room.arena[0] < x < room.arena[2] and room.arena[1] < y < room.arena[3]


def test_a_random_room_tunes_on_its_own_ring_but_never_on_the_evaluations_draws():
    room = rooms.load(rooms.shipped("random-starts"))
    scen = {room.name: room}
    jobs = plan(["run-tumble"], scen, 3, seed=0, duration=10.0)
    evaluation = [j.pose(room) for j in jobs]
    tuning = [j.pose(room) for j in tune_starts.place(jobs, scen)]
    assert tune_starts.ring(room) is room.starts
    assert not set(evaluation) & set(tuning)


def test_tuning_starts_are_reproducible_per_seed_and_differ_across_seeds():
    room = scenarios.scenario("gaussian-position")
    assert tune_starts.pose(room, 100000) == tune_starts.pose(room, 100000)
    poses = [tune_starts.pose(room, s) for s in range(100000, 100020)]
    assert len(set(poses)) == 20


def test_a_trial_on_random_starts_runs_from_them(tmp_path):
    specs = [("gaussian-orientation", {})]
    rand = tune.simulate("run-tumble", {}, specs, 1, 100000, 5.0, starts="random")
    listed = tune.simulate("run-tumble", {}, specs, 1, 100000, 5.0, starts="listed")
    starts = lambda results: [(r["start_x"], r["start_y"]) for r in results]  # noqa: E731
    assert starts(listed) == [(x, y) for x, y, _ in scenarios.THESIS_STARTS]
    assert not set(starts(rand)) & set(starts(listed))
    assert starts(rand) == [tuple(tune_starts.pose(scenarios.scenario("gaussian-orientation"),
                                                   100000 + i)[:2]) for i in range(5)]
