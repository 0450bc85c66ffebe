"""The outputs of ``sim``, ``compare`` and the batch engine are the recorded ones, byte for byte.

``tools/golden.py`` holds the cases (command lines) and the check; the hashes are in
``tests/data/golden.json``. A change that means to change results records them again with
``python tools/golden.py --update`` and says why.
"""

import importlib.util
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def _golden():
    spec = importlib.util.spec_from_file_location("tool_golden", ROOT / "tools" / "golden.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


golden = _golden()


@pytest.mark.parametrize("case", sorted(golden.CASES))
def test_outputs_are_the_recorded_ones(case):
    recorded = golden.load()
    assert recorded[case]["argv"] == golden.CASES[case], "the case changed: record it again"
    assert golden.differences(recorded, {case: golden.run_case(golden.CASES[case])}) == []


def test_a_changed_output_is_named():
    # the check itself: a hash that differs, appears or vanishes is reported by name
    recorded = {"c": {"outputs": {"stdout": "a", "x.csv": "b"}}}
    assert golden.differences(recorded, {"c": {"stdout": "a", "x.csv": "b"}}) == []
    assert golden.differences(recorded, {"c": {"stdout": "z", "y.csv": "b"}}) == [
        "c: stdout differs", "c: x.csv missing", "c: y.csv new"]
