"""Checkpoints: atomic JSON, exact continuation of the learner and its random streams."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest
from hypothesis import given, settings, strategies as st

from minitaxis import checkpoint, seeding
from minitaxis.errors import CheckpointError
from minitaxis.learner import Learner
from minitaxis.motion import Motion
from minitaxis.params import Params

RUN = {"seed": 3, "interval": 0.5, "controller": "learner", "settings": Params().to_dict(),
       "motion": Motion().to_dict()}


def fresh(seed=3):
    streams = {"learner": seeding.stream(seed, "learner"), "motion": seeding.stream(seed, "motion")}
    learner = Learner(Params(), rng=streams["learner"].random)
    motion = Motion(rng=streams["motion"].random)
    return learner, motion, streams


@settings(max_examples=30, deadline=None)
@given(readings=st.lists(st.floats(-1e6, 1e6), min_size=2, max_size=60), cut=st.integers(0, 60))
def test_save_load_continues_exactly(tmp_path_factory, readings, cut):
    cut = min(cut, len(readings))
    path = str(tmp_path_factory.mktemp("ck") / "run.json")
    learner, motion, streams = fresh()
    reference = []
    for x in readings:  # the uninterrupted run
        motion.command(learner.step(x))
        reference.append((learner.phase, learner.state, learner.action, learner.reward,
                          motion.linear, motion.angular))
    final = learner.to_dict()

    learner, motion, streams = fresh()
    for x in readings[:cut]:
        motion.command(learner.step(x))
    checkpoint.save(path, checkpoint.make(RUN, learner, streams, learner.steps, 1.0, "test"))
    del learner, motion, streams

    data = checkpoint.load(path)
    streams = checkpoint.restore_streams(data)
    assert data["controller"]["name"] == "learner"
    learner = Learner.from_dict(data["controller"]["state"], rng=streams["learner"].random)
    motion = Motion(rng=streams["motion"].random, **data["run"]["motion"])
    got = []
    for x in readings[cut:]:
        motion.command(learner.step(x))
        got.append((learner.phase, learner.state, learner.action, learner.reward,
                    motion.linear, motion.angular))
    assert got == reference[cut:]
    assert learner.to_dict() == final
    assert data["decisions"] == cut and data["run"] == RUN


def test_random_state_round_trips_through_json():
    rng = seeding.stream(9, "motion")
    rng.random()
    rng.gauss(0, 1)  # leaves gauss_next set
    state = json.loads(json.dumps(checkpoint.random_state(rng)))
    other = seeding.stream(0, "motion")
    checkpoint.set_random_state(other, state)
    assert [other.random() for _ in range(5)] == [rng.random() for _ in range(5)]
    assert other.gauss(0, 1) == rng.gauss(0, 1)


@pytest.mark.parametrize("state", [{}, {"version": 3}, {"version": 3, "internal": [1, 2],
                                                         "gauss_next": None},
                                   {"version": "x", "internal": [], "gauss_next": None}])
def test_malformed_random_state_is_a_checkpoint_error(state):
    with pytest.raises(CheckpointError):
        checkpoint.set_random_state(seeding.stream(0, "learner"), state)


def test_save_replaces_atomically_and_leaves_no_temporary_file(tmp_path):
    path = tmp_path / "run.json"
    learner, _, streams = fresh()
    checkpoint.save(str(path), checkpoint.make(RUN, learner, streams, 0, None, "first"))
    learner.step(1.0)
    checkpoint.save(str(path), checkpoint.make(RUN, learner, streams, 1, 0.0, "second"))
    assert checkpoint.load(str(path))["reason"] == "second"
    assert os.listdir(tmp_path) == ["run.json"]


def test_a_failed_save_keeps_the_old_file_and_names_the_path(tmp_path):
    path = tmp_path / "run.json"
    learner, _, streams = fresh()
    checkpoint.save(str(path), checkpoint.make(RUN, learner, streams, 0, None, "good"))
    for bad in (float("nan"), float("inf"), object()):  # refused before the file is touched
        with pytest.raises(CheckpointError, match="cannot write checkpoint %r: the run's state "
                                                  "is not storable as JSON" % str(path)):
            checkpoint.save(str(path), {"kind": checkpoint.KIND, "x": bad})
    assert checkpoint.load(str(path))["reason"] == "good"
    assert os.listdir(tmp_path) == ["run.json"]
    target = tmp_path / "a-directory"
    target.mkdir()
    with pytest.raises(OSError) as e:  # the rename fails: the temporary file is removed
        checkpoint.save(str(target), {"kind": checkpoint.KIND})
    assert "a-directory" in str(e.value)
    assert sorted(os.listdir(tmp_path)) == ["a-directory", "run.json"]
    with pytest.raises(OSError) as e:
        checkpoint.save(str(tmp_path / "missing" / "run.json"), {})
    assert "missing" in str(e.value)


def test_a_process_killed_while_saving_leaves_a_valid_checkpoint(tmp_path):
    path = tmp_path / "run.json"
    script = textwrap.dedent("""
        import sys
        from minitaxis import checkpoint
        big = list(range(200000))  # a large file widens the window a torn write would need
        i = 0
        while True:
            checkpoint.save(sys.argv[1], {"kind": checkpoint.KIND, "format": 1, "i": i, "big": big,
                                          "run": {}, "learner": {}, "streams": {}, "decisions": i})
            i += 1
            if i == 2:
                print("ready", flush=True)
    """)
    seen = []
    for delay in (0.013, 0.029, 0.047, 0.071, 0.093):
        proc = subprocess.Popen([sys.executable, "-c", script, str(path)], stdout=subprocess.PIPE)
        assert proc.stdout.readline().strip() == b"ready"
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        data = json.loads(path.read_text())  # never torn (raw JSON: load() is strict on fields)
        assert len(data["big"]) == 200000
        seen.append(data["i"])
    assert all(i >= 1 for i in seen)


def test_load_errors_are_checkpoint_errors_naming_the_file(tmp_path):
    missing = str(tmp_path / "nope.json")
    with pytest.raises(CheckpointError, match="no checkpoint at"):
        checkpoint.load(missing)
    cases = {
        "torn.json": '{"kind": "minitaxis-run-checkpoint", "form',
        "other.json": '{"kind": "something else"}',
        "list.json": "[1, 2]",
        "future.json": json.dumps({"kind": checkpoint.KIND, "format": 99}),
        "partial.json": json.dumps({"kind": checkpoint.KIND, "format": 1, "run": {}}),
    }
    for name, text in cases.items():
        p = tmp_path / name
        p.write_text(text)
        with pytest.raises(CheckpointError) as e:
            checkpoint.load(str(p))
        assert name in str(e.value)
    with pytest.raises(CheckpointError, match="is a directory: expected a checkpoint file"):
        checkpoint.load(str(tmp_path))  # a directory
    (tmp_path / "big.json").write_text('{"kind": "%s", "decisions": %s}' % (checkpoint.KIND,
                                                                          "9" * 400))
    with pytest.raises(CheckpointError, match="out of range: expected a magnitude at most 2"):
        checkpoint.load(str(tmp_path / "big.json"))  # an int of 400 digits: not OverflowError


def test_differences_name_each_changed_parameter():
    changed = dict(RUN, seed=4, settings=dict(RUN["settings"], epsilon=0.2))
    diffs = checkpoint.differences(RUN, changed)
    assert diffs == ["seed: checkpoint 3, requested 4",
                     "settings.epsilon: checkpoint %r, requested 0.2" % Params().epsilon]
    assert checkpoint.differences(RUN, json.loads(json.dumps(RUN))) == []
    assert checkpoint.differences({"a": 1}, {}) == ["a: checkpoint 1, requested '(absent)'"]


def test_restore_streams_needs_both_streams():
    learner, _, streams = fresh()
    data = checkpoint.make(RUN, learner, {"learner": streams["learner"]}, 0, None, "x")
    with pytest.raises(CheckpointError, match="motion"):
        checkpoint.restore_streams(data)
