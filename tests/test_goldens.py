"""The thesis's scenarios behave exactly as before the rooms: golden outputs.

The files under ``tests/goldens/`` were captured from main f8afc0b, before the
scenarios became room files, with ``python tests/test_goldens.py --capture``
(never re-capture to make a change pass: a difference here is a change in what
the thesis scenarios compute). Each case runs a command (or an engine) and
compares its output with the golden one, byte for byte, after removing only
what the rooms add:

* JSON: the keys of :data:`ADDED_KEYS` wherever they occur (the run rows'
  ``decoy_arrival_s``, ``ended_at``, ``start_x``, ``start_y``,
  ``start_heading_deg``; the summaries' ``reach_ci`` and ``ended_at_decoy``;
  the scenario descriptions' ``room``);
* text tables: the Wilson interval after a reach count (``5/5 [56.6-100.0 %]``
  -> ``5/5``) and in the reach column's header (``reached [95% CI]``), and the
  column padding that the wider reach column changes.

Every controller on the batch engine added ``engine`` to the run rows (removed
here as the rooms' keys are), made ``compare``'s default engine the
batch one (the ``compare-scalar`` cases say ``--engine scalar``), and runs the
baselines on the batch engine too: the two ``compare-batch`` goldens were
captured again then, after checking that their learner rows and settings were
the old ones bit for bit (only the baselines' rows, now batch runs, changed).

The presets were retuned on the tuning suite of rooms (``tools/tune_all.py``): the
``compare`` cases run the presets they were captured with,
``tests/goldens/presets-thesis-scenarios.toml`` (the protocol on the four thesis
scenarios), so they still check what the engines compute, not which presets ship.

Trace CSVs are compared by their SHA-256 (they are large); every other output
in full. Engine cases compare the raw result rows at full float precision.
"""

import hashlib
import io
import json
import os
import re
import sys
from contextlib import redirect_stdout

import pytest

HERE = os.path.dirname(os.path.abspath(__file__))
GOLDENS = os.path.join(HERE, "goldens")
PRESETS = os.path.join(GOLDENS, "presets-thesis-scenarios.toml")

ADDED_KEYS = frozenset(("decoy_arrival_s", "ended_at", "start_x", "start_y",
                        "start_heading_deg", "reach_ci", "ended_at_decoy", "room",
                        "engine"))  # "engine": every run row names its engine

# (name, argv, kind): kind "text" or "json" for stdout; "--out" marks a case writing DIR
CLI_CASES = (
    ("sim-default", ["sim"], "text"),
    ("sim-default-json", ["sim", "--format", "json"], "json"),
    ("sim-out", ["sim", "--seeds", "2", "--duration", "300", "--out", "{out}"], "text"),
    ("sim-batch-json", ["sim", "--engine", "batch", "--seeds", "3", "--duration", "400",
                        "--format", "json"], "json"),
    ("sim-batch-out", ["sim", "--engine", "batch", "--duration", "200", "--out", "{out}",
                       "--format", "json"], "json"),
    ("sim-gauss-settings", ["sim", "--scenario", "gaussian-orientation", "--scenario",
                            "gaussian-position", "--param", "noise=0.3", "--param",
                            "sensor_noise=0.05", "--param", "quantum=0.25", "--param",
                            "amplitude=30", "--param", "decay=0.4", "--param", "peak_x=3",
                            "--seeds", "2", "--format", "json"], "json"),
    ("sim-profile-settings", ["sim", "--scenario", "light-profile", "--param", "tail_decay=0.7",
                              "--param", "noise=0.2", "--param", "sensor_offset=0.1",
                              "--param", "sensor_noise=0.1", "--seeds", "2", "--format",
                              "json"], "json"),
    ("sim-lamp-settings", ["sim", "--scenario", "angled-lamp", "--param", "beam_deg=150",
                           "--param", "ambient=5", "--param", "spread_near=0.6", "--param",
                           "sensor_noise=1", "--param", "quantum=2", "--seeds", "2"], "text"),
    ("sim-zones", ["sim", "--scenario", "gaussian-orientation", "--param", "capture_radius=0.5",
                   "--param", "crossing_radius=0.2", "--seeds", "2", "--format", "json"], "json"),
    # (compare's default engine is batch since every controller has a batch form: these
    # name the scalar one)
    ("compare-scalar", ["compare", "--presets", PRESETS, "--seeds", "1", "--duration", "300", "--bootstrap", "200",
                        "--engine", "scalar"], "text"),
    ("compare-scalar-json", ["compare", "--presets", PRESETS, "--seeds", "1", "--duration", "300", "--bootstrap",
                             "200", "--format", "json", "--engine", "scalar"], "json"),
    ("compare-batch", ["compare", "--presets", PRESETS, "--seeds", "2", "--duration", "300", "--bootstrap", "200",
                       "--engine", "batch"], "text"),
    ("compare-batch-json", ["compare", "--presets", PRESETS, "--seeds", "1", "--duration", "300", "--bootstrap", "200",
                            "--engine", "batch", "--format", "json"], "json"),
)

ENGINE_CASES = (("engine-scalar", "scalar", 2), ("engine-batch", "batch", 4))


def _run_cli(argv, out_dir):
    from minitaxis.cli import main

    argv = [a.replace("{out}", out_dir) for a in argv]
    buf = io.StringIO()
    with redirect_stdout(buf):
        status = main(argv)
    assert status == 0, (argv, status)
    return buf.getvalue()


def _out_files(out_dir):
    """``{name: text}`` of summaries and ``{name: sha256}`` of traces a run wrote."""
    texts, hashes = {}, {}
    for name in sorted(os.listdir(out_dir)):
        with open(os.path.join(out_dir, name), "rb") as f:
            data = f.read()
        if name.endswith(".csv"):
            hashes[name] = hashlib.sha256(data).hexdigest()
        else:
            texts[name] = data.decode("utf-8")
    return texts, hashes


def _jobs(seeds):
    from sim.engine import Job
    from sim.scenarios import NAMES

    return [Job(name, start_index=i, seed=1000 + 7 * i + k, duration_s=400.0,
                action_bins=(i == 0))
            for name in NAMES for i in range(5) for k in range(seeds)]


def _engine_rows(engine, seeds):
    from sim.engine import get_engine

    rows = get_engine(engine)(_jobs(seeds))
    return json.dumps(rows, sort_keys=True) + "\n"


# -- normalising away what the rooms add -------------------------------------------------

def strip_added(obj):
    """``obj`` (parsed JSON) without the keys of :data:`ADDED_KEYS`, at any depth."""
    if isinstance(obj, dict):
        return dict((k, strip_added(v)) for k, v in obj.items() if k not in ADDED_KEYS)
    if isinstance(obj, list):
        return [strip_added(v) for v in obj]
    return obj


def json_text(text):
    """JSON text normalised: the added keys removed, dumped as the commands dump it; the
    ``presets`` label of a compare given :data:`PRESETS` reads ``"shipped"``, as it did
    when those presets shipped (the file's name, not a computed result)."""
    doc = strip_added(json.loads(text))
    used = doc.get("settings") if isinstance(doc, dict) else None
    if isinstance(used, dict) and used.get("presets") == PRESETS:
        used["presets"] = "shipped"
    return json.dumps(doc, sort_keys=True, allow_nan=False, indent=2) + "\n"


_WILSON = re.compile(r"(\d+/\d+) \[\d+(?:\.\d+)?-\d+(?:\.\d+)? %\]")


def table_text(text):
    """A text table normalised: Wilson intervals after counts removed, runs of spaces
    between columns made one (the reach column is wider with its interval)."""
    from sim.metrics import LEGEND_TITLE

    out = []
    lines = text.splitlines()
    if LEGEND_TITLE in lines:  # the legend the tables gained, not a computed result
        lines = lines[:lines.index(LEGEND_TITLE)]
        while lines and not lines[-1]:
            lines.pop()
    for line in lines:
        line = _WILSON.sub(r"\1", line).replace("reached [95% CI]", "reached")
        out.append(re.sub(r" {2,}", "  ", line).rstrip())
    return "\n".join(out) + "\n"


def _normal(kind, text):
    return json_text(text) if kind == "json" else table_text(text)


# -- capture -------------------------------------------------------------------------------

def _path(name):
    return os.path.join(GOLDENS, name)


def capture():
    """Write every golden (run on the code whose behaviour they pin)."""
    import tempfile

    os.makedirs(GOLDENS, exist_ok=True)
    for name, argv, kind in CLI_CASES:
        with tempfile.TemporaryDirectory() as tmp:
            out_dir = os.path.join(tmp, "out")
            text = _run_cli(argv, out_dir)
            with open(_path(name + ".stdout"), "w", encoding="utf-8") as f:
                f.write(text)
            if "{out}" in argv:
                texts, hashes = _out_files(out_dir)
                for fname, body in texts.items():
                    with open(_path("%s.%s" % (name, fname)), "w", encoding="utf-8") as f:
                        f.write(body)
                with open(_path(name + ".traces.json"), "w", encoding="utf-8") as f:
                    f.write(json.dumps(hashes, sort_keys=True, indent=1) + "\n")
    for name, engine, seeds in ENGINE_CASES:
        with open(_path(name + ".json"), "w", encoding="utf-8") as f:
            f.write(_engine_rows(engine, seeds))


def _golden(name):
    with open(_path(name), encoding="utf-8") as f:
        return f.read()


# -- the tests -----------------------------------------------------------------------------

@pytest.mark.parametrize("name,argv,kind", CLI_CASES, ids=[c[0] for c in CLI_CASES])
def test_cli_output_is_unchanged(name, argv, kind, tmp_path):
    out_dir = str(tmp_path / "out")
    text = _run_cli(argv, out_dir)
    assert _normal(kind, text) == _normal(kind, _golden(name + ".stdout"))
    if "{out}" in argv:
        texts, hashes = _out_files(out_dir)
        assert hashes == json.loads(_golden(name + ".traces.json")), "trace CSVs differ"
        for fname, body in texts.items():
            if not os.path.exists(_path("%s.%s" % (name, fname))):
                continue  # a file the command did not write before
            want = _golden("%s.%s" % (name, fname))
            file_kind = "json" if fname.endswith(".json") else "text"
            assert _normal(file_kind, body) == _normal(file_kind, want), fname


@pytest.mark.parametrize("name,engine,seeds", ENGINE_CASES, ids=[c[0] for c in ENGINE_CASES])
def test_engine_rows_are_unchanged(name, engine, seeds):
    assert json_text(_engine_rows(engine, seeds)) == json_text(_golden(name + ".json"))


def test_the_normalisation_removes_only_what_issue_17_adds():
    row = {"arrival_s": 1.5, "ended_at": "target", "start_x": 0.0, "nested": [{"reach_ci": 1}]}
    assert strip_added(row) == {"arrival_s": 1.5, "nested": [{}]}
    assert table_text("reached  5/5 [56.6-100 %]  x\n") == "reached  5/5  x\n"
    assert table_text("controller  reached [95% CI]  y\n") == "controller  reached  y\n"
    assert table_text("summary: reached 5/5 [57-100 %]; crossed 5/5\n") == \
        "summary: reached 5/5; crossed 5/5\n"


if __name__ == "__main__":
    if sys.argv[1:] != ["--capture"]:
        sys.exit("usage: python tests/test_goldens.py --capture  (only on the reference code)")
    sys.path.insert(0, os.path.dirname(HERE))
    capture()
