"""The log says what produced it, and every reader keeps up: provenance, checkpoints, settings.

- the provenance lines (controller, settings, seed, version, sensor, drive) a
  ``run`` writes round-trip through ``report``, from the log and from the bag
  (its ``custom_data``); ordinary CSV readers read the log past them;
- ``run --controller``: the shipped tuned preset, ``--presets none`` and
  ``--presets FILE``, ``--config``/``--param`` on top; two sensors or a one-line
  refusal; a checkpoint resumed under another controller is refused in one line;
  a format-1 checkpoint (the learner's, of an earlier version) still resumes;
- one settings file for ``twin``, ``sim``, ``compare``, ``run`` and ``tune``: each uses what
  applies to it and names the rest in one line.

In this process (the ``cli`` fixture), on the bench or on the simulator's drive
(``run_support.sim_plugin``, a drive with odometry, for the report's poses).
"""

import csv
import json
import sys
from html.parser import HTMLParser

import pytest

from minitaxis import __version__, checkpoint, controllers
from run_support import provenance, replay_logged, rows, sim_plugin
from sim import presets

BENCH = ["--sensor", "tsl2591:emulated=200", "--drive", "none", "--steps", 2]


class Text(HTMLParser):
    def __init__(self):
        super().__init__()
        self.text = []

    def handle_data(self, data):
        self.text.append(data)


def page_text(path):
    parser = Text()
    parser.feed(path.read_text(encoding="utf-8"))
    return " ".join(parser.text)


@pytest.fixture
def simulated_drive(monkeypatch):
    monkeypatch.setitem(sys.modules, "hal.ros2.plugin", sim_plugin())


def test_the_provenance_round_trips_through_report_from_the_log_and_the_bag(
        tmp_path, cli, simulated_drive):
    pytest.importorskip("rosbags")
    log, bag = tmp_path / "es.csv", tmp_path / "es-bag"
    status, _, err = cli("run", "--sensor", "tsl2591:emulated=200", "--drive", "create3:/r1",
                         "--controller", "extremum-seeking", "--steps", 8, "--seed", 3,
                         "--param", "extremum-seeking.gain=40", "--diagnostics", "off",
                         "--log", log, "--bag", bag)
    assert status == 0, err
    (block,) = provenance(log)
    written = block.info
    tuned = presets.load()["extremum-seeking"]
    assert written["controller"] == "extremum-seeking" and written["seed"] == 3
    assert written["version"] == __version__ and written["drive"] == "create3:/r1"
    assert written["sensor"] == ["tsl2591:emulated=200"] and written["interval"] == 0.1
    assert written["settings"]["gain"] == 40.0  # --param over the preset ...
    assert written["settings"]["washout"] == tuned["washout"]  # ... over the code defaults
    # report reads it back from the log and from the bag, exactly
    from sim.report import load_log

    for source in (log, bag):
        (study,) = load_log(str(source), (1.0, 0.0), data=None if source == log else
                            _bag_text(bag))
        assert [b.info for b in study.provenance] == [written]
        assert study.controller == "extremum-seeking"
    out = tmp_path / "page"
    status, _, err = cli("report", bag, "--peak", "1,0", "--out", out)
    assert status == 0, err
    text = page_text(out / "index.html")
    for shown in ("extremum-seeking", "gain=40", "tsl2591:emulated=200", "create3:/r1",
                  __version__, block.started):
        assert shown in text, shown
    assert not (out / "es-bag-actions.png").exists()  # the controller has no actions


def _bag_text(bag):
    from hal.ros2 import bag as bags

    return bags.trace_text(str(bag)).encode("utf-8")


def test_ordinary_csv_readers_read_the_log_past_its_provenance(tmp_path, cli):
    numpy = pytest.importorskip("numpy")
    log = tmp_path / "run.csv"
    assert cli("run", *BENCH, "--interval", 0.1, "--log", log)[0] == 0
    with open(log, newline="") as f:  # the recipe of the docs: skip the # lines
        table = list(csv.DictReader(line for line in f if not line.startswith("#")))
    assert len(table) == 2 and float(table[0]["reading"]) > 0
    with open(log) as f:
        array = numpy.genfromtxt((line for line in f if not line.startswith("#")),
                                 delimiter=",", names=True, dtype=None, encoding=None)
    assert list(array["reading"]) == [float(r["reading"]) for r in table]


def test_run_starts_from_the_shipped_preset_or_none_or_a_file(tmp_path, cli):
    tuned = presets.load()["run-tumble"]
    for extra, expect in ((), tuned), (("--presets", "none"), {}):
        log = tmp_path / ("rt%d.csv" % len(extra))
        assert cli("run", *BENCH, "--steps", 1, "--controller", "run-tumble", "--log", log,
                   *extra)[0] == 0
        settings = provenance(log)[0].info["settings"]
        for name in ("active_speed", "turn_rate_min", "interval"):
            default = controllers.get("run-tumble").full_settings({})[name]
            assert settings[name] == expect.get(name, default), name
    mine = tmp_path / "mine.toml"
    mine.write_text('[run-tumble]\nactive_speed = 0.11\n\n[learner]\nepsilon = 0.3\n')
    config = tmp_path / "over.toml"
    config.write_text("turn_rate_max = 1.7\n")
    log = tmp_path / "rt-file.csv"
    status, _, err = cli("run", *BENCH, "--steps", 1, "--controller", "run-tumble", "--presets", mine,
                         "--config", config, "--param", "turn_rate_min=1.2", "--log", log)
    assert status == 0, err
    settings = provenance(log)[0].info["settings"]
    assert (settings["active_speed"], settings["turn_rate_max"], settings["turn_rate_min"]) \
        == (0.11, 1.7, 1.2)
    # the learner's default run replays with exactly what its log records
    log = tmp_path / "learner.csv"
    assert cli("run", "--sensor", "tsl2591:emulated=200", "--drive", "none", "--steps", 3,
               "--interval", 0.1, "--log", log)[0] == 0
    assert provenance(log)[0].info["settings"]["epsilon"] == presets.load()["learner"]["epsilon"]
    replay_logged(log)


@pytest.mark.parametrize("argv, said", [
    (["--controller", "braitenberg"], "controller braitenberg reads two sensors: give --sensor "
                                      "twice, left then right (got 1: 'tsl2591:emulated=200')"),
    (["--sensor", "tsl2591:emulated=10"], "controller learner reads one sensor: give --sensor "
                                          "once (got 2"),
    (["--controller", "moon"], "unknown controller 'moon': expected one of learner, "),
    (["--presets", "/no/such/presets.toml"], "cannot read presets"),
    (["--param", "bogus=1"], "unknown setting 'bogus'"),
    (["--controller", "extremum-seeking", "--integration-ms", "200"],
     "the decision interval 0.1 s of extremum-seeking is shorter than the sensor's integration "
     "time 0.2 s"),
])
def test_run_refuses_in_one_line(cli, argv, said):
    status, out, err = cli("run", *BENCH, *argv)
    assert status == 2 and out == "" and err.count("\n") == 1, err
    assert said in err


def test_two_sensors_drive_braitenberg_and_the_log_holds_their_mean(tmp_path, cli):
    log = tmp_path / "b.csv"
    status, _, err = cli("run", "--sensor", "tsl2591:emulated=300", "--sensor",
                         "tsl2591:emulated=100", "--drive", "none", "--steps", 2,
                         "--controller", "braitenberg", "--interval", 0.2, "--log", log)
    assert status == 0, err
    readings = [float(r["reading"]) for r in rows(log)]
    assert all(150 < x < 250 for x in readings)  # the mean of the two (about 200 lux)
    assert provenance(log)[0].info["sensor"] == ["tsl2591:emulated=300",
                                                 "tsl2591:emulated=100"]


def test_a_checkpoint_resumes_only_under_its_controller(tmp_path, cli):
    ck = tmp_path / "ck.json"
    assert cli("run", *BENCH, "--interval", 0.1, "--controller", "random-walk",
               "--checkpoint", ck)[0] == 0
    data = checkpoint.load(str(ck))
    assert data["controller"]["name"] == data["run"]["controller"] == "random-walk"
    status, out, err = cli("run", *BENCH, "--interval", 0.1, "--checkpoint", ck, "--resume")
    assert status == 2 and err.count("\n") == 1
    assert "holds a run of controller random-walk, not learner: resume it with --controller " \
           "random-walk" in err
    status, _, err = cli("run", *BENCH, "--interval", 0.1, "--controller", "random-walk",
                         "--checkpoint", ck, "--resume")
    assert status == 0, err
    assert checkpoint.load(str(ck))["decisions"] == 4


def test_a_format_1_checkpoint_of_the_learner_still_resumes(tmp_path, cli):
    ck = tmp_path / "ck.json"
    argv = [*BENCH, "--interval", 0.1, "--presets", "none", "--checkpoint", ck]
    assert cli("run", *argv)[0] == 0
    data = json.loads(ck.read_text())
    old = dict(data, format=1, learner=data.pop("controller")["state"])
    old["run"] = dict(data["run"], learner=data["run"]["settings"])
    for key in ("settings", "controller"):
        old["run"].pop(key)
    ck.write_text(json.dumps(old))
    status, _, err = cli("run", *argv, "--resume")
    assert status == 0, err
    assert checkpoint.load(str(ck))["format"] == checkpoint.FORMAT


def test_one_settings_file_serves_every_command(tmp_path, cli):
    """What ``tune --out`` writes for extremum seeking, with a learner and a scenario setting:
    every command takes it, uses its part and names the rest in one line."""
    config = tmp_path / "tuned.toml"
    config.write_text(presets.dumps_toml({
        "extremum-seeking.gain": 50.0, "extremum-seeking.interval": 0.1, "epsilon": 0.2,
        "active_speed": 0.1, "interval": 1.2, "sensor_noise": 0.5, "profile": "x.csv"}))
    base = ["--config", config]
    sim = ["--scenario", "gaussian-position", "--duration", 5, "--seeds", 1]
    said = {}
    for command, argv in (
            ("sim", ["sim", *sim, *base]),
            ("compare", ["compare", "--controller", "extremum-seeking", *sim, *base]),
            ("run", ["run", *BENCH, "--controller", "extremum-seeking", *base])):
        status, _, err = cli(*argv)
        assert status == 0, err
        lines = [line for line in err.splitlines() if "not used by" in line]
        assert len(lines) == 1, err
        said[command] = lines[0]
    assert "not used by sim, which runs the learner (extremum-seeking.gain, " in said["sim"]
    assert "settings of other scenarios are theirs: not used by gaussian-position (profile)" \
        in said["sim"]
    assert "learner settings are the learner's: not used by this comparison (epsilon)" \
        in said["compare"]
    assert "learner settings are the learner's: not used by extremum-seeking (epsilon)" \
        in said["run"]
    assert "scenario settings are the simulator's and the twin's: not used by run " \
           "(sensor_noise, profile)" in said["run"]


def test_the_twin_names_the_controller_settings_it_does_not_use(tmp_path, capsys):
    from minitaxis.cli import build_parser, twin_cmd

    config = tmp_path / "tuned.toml"
    config.write_text('epsilon = 0.2\n"extremum-seeking.gain" = 50.0\nambient = 3.0\n'
                      'profile = "x.csv"\n')
    args = build_parser().parse_args(["twin", "--config", str(config)])
    scen, pose, arena = twin_cmd.build(args)
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "learner and CONTROLLER.NAME settings are the controller's: not used by the twin " \
           "(epsilon, extremum-seeking.gain)" in err
    assert "settings of other scenarios are theirs: not used by angled-lamp (profile)" in err
    assert scen.describe()["settings"]["ambient"] == 3.0  # its own part is used


def test_blocks_parse_back_with_resumptions_and_notes():
    from minitaxis import provenance as prov
    from sim.report.page import _provenance_html

    info = {"version": "9", "controller": "run-tumble", "settings": {"active_speed": 0.1},
            "seed": 2, "interval": 0.5, "sensor": ["serial:/dev/x"], "drive": "none"}
    later = dict(info, drive="create3", settings={"active_speed": 0.2})
    text = prov.block(info, "T0") + "# a person's note\n" + prov.block(later, "T1", 12)
    comments = [(i, line[1:]) for i, line in enumerate(text.splitlines(), 1)]
    blocks, notes = prov.parse(comments)
    assert [b.info for b in blocks] == [info, later]
    assert [(b.started, b.resumed_after) for b in blocks] == [("T0", None), ("T1", 12)]
    assert notes == [(9, " a person's note")]
    page = "\n".join(_provenance_html(blocks))
    assert "after decision 12, T1; changed: settings active_speed=0.2; drive create3" in page
    with pytest.raises(ValueError, match="line 3: settings"):
        prov.parse([(1, " minitaxis run: started T"), (3, " settings: {not json")])


def test_nothing_one_command_takes_is_refused_by_another(tmp_path, capsys):
    """Every setting name of every kind (the learner's, the motion's, the interval, every
    controller's own ``CONTROLLER.NAME``, every scenario's and room's), at a valid value,
    in one file: sim, compare, twin and ``run`` under every controller plan with it (no
    run starts), each naming what it does not use in one line."""
    from minitaxis import motion, params
    from minitaxis.cli import build_parser, compare_cmd, run_cmd, settings_use, sim_cmd, twin_cmd
    from sim import scenarios

    values = dict(params.Params().to_dict(), **motion.Motion().to_dict())
    values["interval"] = 1.0
    for entry in controllers.CONTROLLERS:
        values.update(("%s.%s" % (entry.name, s.name), s.default) for s in entry.settings
                      if s.default is not None)
    for spec in scenarios.SETTINGS.values():
        values.update((s.name, s.default) for s in spec
                      if s.default is not None and s.name not in values)
    values.update(profile="x.csv", tail_decay=1.0, saturation=60000.0, shot_noise=0.0)
    assert set(settings_use.scenario_names()) <= set(values)
    config = tmp_path / "every.toml"
    config.write_text(presets.dumps_toml(values))
    parse = build_parser().parse_args
    study = ["--scenario", "gaussian-position", "--duration", "5", "--seeds", "1",
             "--config", str(config)]
    planners = {"sim": lambda: sim_cmd.plan(parse(["sim", *study])),
                "compare": lambda: compare_cmd.build(parse(["compare", *study])),
                "twin": lambda: twin_cmd.build(parse(["twin", "--config", str(config)]))}
    for entry in controllers.CONTROLLERS:
        sensors = ["--sensor", "tsl2591:emulated=200"] * (2 if entry.sensors == 2 else 1)
        planners["run --controller " + entry.name] = (lambda argv: lambda: settings_use.note(
            "run", run_cmd._plan(parse(argv))[1].unused))(  # as run says it, once opened
            ["run", *sensors, "--drive", "none", "--controller", entry.name, "--config",
             str(config)])
    for command, plan in planners.items():
        plan()  # a refusal (UsageError) fails here, naming nothing taken elsewhere
        err = capsys.readouterr().err
        assert err.count("not used by") >= 1 and len(
            [line for line in err.splitlines() if "not used by" in line]) == 1, (command, err)


def test_tune_takes_the_file_of_another_controller_naming_what_it_does_not_use(tmp_path,
                                                                              capsys):
    from minitaxis.cli import build_parser, tune_cmd

    config = tmp_path / "es.toml"  # what tune --out wrote for extremum seeking, and more
    config.write_text(presets.dumps_toml({"extremum-seeking.gain": 50.0, "epsilon": 0.2,
                                          "turn_rate_max": 1.7, "ambient": 3.0}))
    args = build_parser().parse_args(["tune", "--controller", "run-tumble", "--scenario",
                                      "gaussian-position", "--config", str(config),
                                      "--storage", "sqlite:///%s" % (tmp_path / "t.db")])
    plan = tune_cmd.build(args)  # no trial runs
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "learner settings are the learner's: not used by run-tumble (epsilon)" in err
    assert "other controllers' settings are theirs: not used by run-tumble " \
           "(extremum-seeking.gain)" in err
    assert "settings of other scenarios are theirs: not used by gaussian-position " \
           "(ambient)" in err
    assert plan["fixed"] == {"turn_rate_max": 1.7} and "turn_rate_max" not in plan["space"]
