"""Golden outputs: what ``sim``, ``compare`` and the batch engine print and write, by hash.

    python tools/golden.py                 # check against tests/data/golden.json (exit 1 if not)
    python tools/golden.py --update        # record the current outputs as the golden ones
    python tools/golden.py --write DIR     # also write every output under DIR (to diff them)

Each case is a ``minitaxis`` command line, run in this process; its stdout and every
file it writes under ``--out`` (the run's directory replaced by ``OUT`` in their text)
are hashed with SHA-256. A refactoring that must not change results leaves every hash
as it was; a change that means to change results updates the file with ``--update`` and
says why in its commit. ``tests/test_golden.py`` runs the check.
"""

import argparse
import contextlib
import hashlib
import io
import json
import os
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
GOLDEN = ROOT / "tests" / "data" / "golden.json"

# name -> argv; "{out}" is replaced by a fresh directory whose files are hashed too.
CASES = {
    "sim-json": ["sim", "--seeds", "2", "--format", "json"],
    "sim-table": ["sim", "--seeds", "1", "--duration", "400"],
    "sim-batch-json": ["sim", "--seeds", "2", "--engine", "batch", "--format", "json"],
    "sim-out": ["sim", "--seeds", "1", "--duration", "300", "--scenario", "angled-lamp",
                "--scenario", "light-profile", "--out", "{out}"],
    "compare-json": ["compare", "--seeds", "1", "--duration", "300", "--bootstrap", "200",
                     "--format", "json"],
    "compare-table": ["compare", "--seeds", "1", "--duration", "200", "--bootstrap", "200",
                      "--presets", "none", "--param", "extremum-seeking.gain=20"],
    "compare-batch-json": ["compare", "--seeds", "1", "--duration", "300", "--bootstrap",
                           "200", "--engine", "batch", "--format", "json"],
    "compare-out": ["compare", "--seeds", "1", "--duration", "150", "--bootstrap", "100",
                    "--scenario", "gaussian-orientation", "--out", "{out}"],
}


def _digest(data):
    return hashlib.sha256(data).hexdigest()


def run_case(argv, write=None):
    """``{output name: sha256}`` of one case (stdout, and every file under ``{out}``)."""
    from minitaxis.cli import main

    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "out")
        args = [a.replace("{out}", out) for a in argv]
        stdout, stderr = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
            status = main(args)
        if status != 0:
            raise RuntimeError("minitaxis %s exited %s: %s" % (" ".join(args), status,
                                                               stderr.getvalue()))
        outputs = {"stdout": stdout.getvalue().encode("utf-8")}
        if "{out}" in " ".join(argv):
            for path in sorted(Path(out).rglob("*")):
                if path.is_file():
                    text = path.read_bytes().replace(out.encode("utf-8"), b"OUT")
                    outputs[path.relative_to(out).as_posix()] = text
    if write is not None:
        for name, data in outputs.items():
            target = Path(write) / name if name != "stdout" else Path(write) / "stdout.txt"
            target.parent.mkdir(parents=True, exist_ok=True)
            target.write_bytes(data)
    return dict((name, _digest(data)) for name, data in outputs.items())


def collect(names=None, write=None):
    """``{case: {output: sha256}}`` for ``names`` (default every case)."""
    return dict((name, run_case(CASES[name], None if write is None else os.path.join(write, name)))
                for name in (names or CASES))


def load():
    """The recorded ``{case: {"argv": [...], "outputs": {output: sha256}}}``."""
    with open(GOLDEN, encoding="utf-8") as f:
        return json.load(f)


def differences(recorded, current):
    """Lines naming every output whose hash differs (or that appeared or vanished)."""
    lines = []
    for case, outputs in current.items():
        old = recorded.get(case, {}).get("outputs", {})
        for name in sorted(set(old) | set(outputs)):
            if old.get(name) != outputs.get(name):
                lines.append("%s: %s %s" % (case, name, "missing" if name not in outputs
                                            else "new" if name not in old else "differs"))
    return lines


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--update", action="store_true", help="record the current outputs")
    parser.add_argument("--write", metavar="DIR", help="also write every output under DIR")
    parser.add_argument("case", nargs="*", help="cases to run (default all): %s"
                        % ", ".join(CASES))
    args = parser.parse_args(argv)
    for name in args.case:
        if name not in CASES:
            parser.error("unknown case %r: expected one of %s" % (name, ", ".join(CASES)))
    current = collect(args.case or None, args.write)
    if args.update:
        recorded = load() if GOLDEN.exists() else {}
        for case, outputs in current.items():
            recorded[case] = {"argv": CASES[case], "outputs": outputs}
        GOLDEN.parent.mkdir(parents=True, exist_ok=True)
        GOLDEN.write_text(json.dumps(recorded, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        print("golden: recorded %d case(s) in %s" % (len(current), GOLDEN.relative_to(ROOT)))
        return 0
    diffs = differences(load(), current)
    for line in diffs:
        print("golden: " + line)
    print("golden: %d case(s), %s" % (len(current), "%d difference(s)" % len(diffs) if diffs
                                      else "all identical"))
    return 1 if diffs else 0


if __name__ == "__main__":
    sys.exit(main())
