"""The one assembly point of a simulated run (sim.engine.simulate) and the controllers by name."""

import ast
import io
import math
import pathlib

import pytest

from minitaxis import controllers as registry
from minitaxis.baselines.braitenberg import Braitenberg2b
from minitaxis.errors import BadParameter, BadReading
from minitaxis.loop import LearnerController
from minitaxis.seeding import stream
from sim import controllers
from sim.engine import (RESULT_KEYS, Job, result_row, rows_recorder, run, sim_ports, simulate,
                        trace_recorder)
from sim.scenarios import scenario
from sim.stereo import StereoModel, StereoReading, StereoSensor
from sim.world import SimSensor, World

ROOT = pathlib.Path(__file__).resolve().parents[1]


def test_simulate_is_what_run_does_for_a_job():
    scen = scenario("angled-lamp")
    job = Job("angled-lamp", start_index=3, seed=5, duration_s=120.0, action_bins=True)
    rows_a, rows_b = [], []
    a = run(job, scen, rows=rows_a)
    ctl = controllers.build("learner", 5)
    buf = io.StringIO()
    b = simulate(scen, job.pose(scen), ctl, 5, 120.0, job.interval_s,
                 [rows_recorder(rows_b), trace_recorder(buf)], start_index=3, action_bins=True)
    assert a == b and rows_a == rows_b
    assert tuple(b)[:len(RESULT_KEYS)] == RESULT_KEYS and "action_bins" in b
    assert buf.getvalue().count("\n") == len(rows_b) + 1  # header + one line per row
    c = simulate(scen, job.pose(scen), controllers.build("learner", 6), 6, 120.0)
    assert c["start_index"] is None and c["seed"] == 6 and c != b


def test_result_row_keys_and_order():
    row = result_row("s", 1, 2, (0.0, 1.0, 90.0),
                     {"retention": None, "closest_m": 3.0, "crossing_s": None, "arrival_s": None},
                     7, 0, (1.0, 2.0, 3.0))
    assert tuple(row) == RESULT_KEYS
    assert row["start"] == [0.0, 1.0] and row["final"] == [1.0, 2.0, 3.0]
    assert "action_bins" in result_row("s", 1, 2, (0, 0, 0), row, 7, 0, (0, 0, 0), {"n": []})


def test_the_batch_engine_returns_the_same_row_shape():
    pytest.importorskip("numpy")
    from sim.batch import run_jobs

    job = Job("gaussian-position", start_index=1, seed=3, duration_s=30.0)
    (batch,) = run_jobs([job])
    scalar = run(job)
    assert list(batch) == list(scalar) == list(RESULT_KEYS)


def test_the_stereo_sensor_model_reads_the_front_sensor_and_the_pair():
    scen = scenario("gaussian-orientation", noise=0.3)
    world = World(1.0, 2.0, 0.5)
    port = sim_ports(world, scen, 9, StereoModel()).sensor
    front = SimSensor(world, scen.field, scen.sensor_offset, scen.sensor_noise, scen.quantum,
                      stream(9, "world"))
    pair = StereoSensor(world, scen.field, noise=scen.sensor_noise, quantum=scen.quantum,
                        rng=stream(9, "world"))
    for _ in range(3):
        r = port.read()
        assert isinstance(r, StereoReading)
        assert float(r) == front.read()
        assert (r.left, r.right) == pair.read_pair()
        assert r.left != r.right  # two sensors at +-45 deg see different light
    assert sim_ports(world, scen, 9).sensor.read() == SimSensor(
        world, scen.field, rng=stream(9, "world")).read()  # no model: the scenario's sensor
    with pytest.raises(BadParameter, match="angle"):
        StereoModel(angle=2.0)


def test_braitenberg_through_simulate_uses_both_sensors():
    scen = scenario("gaussian-position")
    name = "braitenberg"
    ctl = controllers.build(name, 0)
    assert isinstance(ctl, Braitenberg2b)
    model = controllers.sensor_model(name)
    assert isinstance(model, StereoModel)
    step = registry.get(name).interval()
    assert step == 0.5
    climbed = simulate(scen, (0.0, 0.0, 0.0), ctl, 0, 120.0, step, sensor_model=model)
    assert climbed["closest_m"] < 0.3
    with pytest.raises(BadReading, match="two-sensor"):  # one sensor is not enough for it
        simulate(scen, (0.0, 0.0, 0.0), controllers.build(name, 0), 0, 10.0, step)


def test_controllers_by_name():
    assert registry.NAMES[0] == "learner"
    for name in registry.NAMES:
        ctl = controllers.build(name, 1)
        assert callable(ctl.act)
        assert (controllers.sensor_model(name) is not None) == (name == "braitenberg")
    assert isinstance(controllers.build("learner:filter", 1, {"filter_window": 3}),
                      LearnerController)
    assert registry.get("learner:filter").merged({"filter_window": 6}) == {"filter_window": 6}
    assert registry.get("learner").interval(default=2.0) == 2.0
    assert registry.get("extremum-seeking").interval(default=2.0) == pytest.approx(0.1)
    with pytest.raises(BadParameter, match="'nope'"):
        controllers.build("nope", 1)
    with pytest.raises(BadParameter, match="epsilon"):
        registry.get("learner").check({"epsilon": 2.0})
    # a variant by name is the variant, with or without its settings passed again
    filtered = registry.get("learner:filter")
    plain = controllers.build("learner", 2, filtered.variant)
    named = controllers.build("learner:filter", 2)
    again = controllers.build("learner:filter", 2, filtered.merged())
    unfiltered = controllers.build("learner", 2)
    logs = {id(c): [] for c in (plain, named, again, unfiltered)}
    for k in range(60):
        reading = 10.0 + (k * 7919 % 13) * 0.5
        for c in (plain, named, again, unfiltered):
            c.act(reading)
            logs[id(c)].append((c.phase, c.state, c.action, c.reward, c.linear, c.angular))
    assert logs[id(plain)] == logs[id(named)] == logs[id(again)]
    assert logs[id(unfiltered)] != logs[id(named)]  # the variant is not the plain learner
    # same name and seed: the same controller, decision for decision
    a, b = controllers.build("random-walk", 4), controllers.build("random-walk", 4)
    for reading in (1.0, 2.0, 1.5, 3.0):
        a.act(reading)
        b.act(reading)
        assert (a.linear, a.angular) == (b.linear, b.angular)


def test_job_settings_have_one_name_each():
    job = Job("gaussian-position", controller_settings={"epsilon": 0.2},
              motion_settings={"active_speed": 0.2})
    assert job.controller_settings == {"epsilon": 0.2}
    assert job.motion_settings == {"active_speed": 0.2}
    assert Job("gaussian-position").controller_settings == {}
    with pytest.raises(TypeError):
        Job("gaussian-position", learner={})  # the names before 0.1.0 are gone (CHANGELOG.md)
    assert not hasattr(job, "learner") and not hasattr(job, "motion")


def _imports(path):
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
        elif isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
    return out


def test_scenarios_are_data_world_and_metrics_are_not_imported_at_module_level():
    tree = ast.parse((ROOT / "sim" / "scenarios.py").read_text())
    top = set()
    for node in tree.body:
        if isinstance(node, ast.ImportFrom):
            top.add(node.module)
    assert "sim.world" not in top and "sim.metrics" not in top
    assert "sim.compare" not in _imports(ROOT / "sim" / "engine.py")
    assert math.isclose(scenario("light-profile").capture_radius, 1.0)


# -- one name for each thing ----------------------------------------------------------------

def test_the_world_tells_its_observer_add_motion():
    class Observer:
        def __init__(self):
            self.pieces = []

        def add_motion(self, *args):
            self.pieces.append(args)

    obs = Observer()
    world = World(0.0, 0.0, 0.0, observer=obs)
    world.v, world.w = 0.3, 0.1
    world.advance(2.0)
    assert world.observer is obs and len(obs.pieces) == 1

    class OnlyArc:  # the method's name before 0.1.0: not an observer any more
        def arc(self, *args):
            pass

    for bad in (object(), OnlyArc()):
        with pytest.raises(BadParameter, match="add_motion"):
            World(observer=bad)
