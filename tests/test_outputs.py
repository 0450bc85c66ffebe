"""The output opener (minitaxis.outputs), fuzzed: links, same files, collisions, live holders.

Each example builds a folder, picks for each output (a log, a checkpoint, a
second log) a path of some kind: a new name, an empty or a full file, a
symlink or a hard link to another output's file, another output's lock file
or save temporary, a directory, a FIFO, a file a live run holds. An oracle
written from the construction (not from the opener's code) says whether the
set must be refused; the property: refused exactly then, in one line, with
every file that existed byte for byte as it was and nothing new left behind;
else opened, every output a file of its own, appended (what was there stays
the prefix) and every lock released at the end.
"""

import os
import stat

import pytest
from hypothesis import HealthCheck, event, given, settings, strategies as st

from minitaxis import outputs
from minitaxis.errors import OutputError

TRACE = b"t,x,y,heading,reading,phase,state,action,reward,hazard\n0.000000,,,,1.0,0,0,0,0.0,\n"
KINDS = ("new", "new", "empty", "data", "symlink", "hardlink", "lock-of", "tmp-of", "directory",
         "fifo", "held")
ROLES = (("--log", outputs.LOG), ("--checkpoint", outputs.CHECKPOINT), ("--record", outputs.LOG))


def _snapshot(root):
    """Every entry under ``root``: path -> (kind, bytes of regular files)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames + filenames:
            path = os.path.join(dirpath, name)
            st_ = os.lstat(path)
            if stat.S_ISREG(st_.st_mode):
                with open(path, "rb") as f:
                    out[path] = ("file", f.read())
            else:
                out[path] = (stat.S_IFMT(st_.st_mode), None)
    return out


@st.composite
def plans(draw):
    roles = [r for r in ROLES if draw(st.booleans()) or r[0] == "--log"]
    picks = []
    for i, _ in enumerate(roles):
        kind = draw(st.sampled_from(KINDS))
        other = draw(st.integers(0, max(0, i - 1)))
        picks.append((kind, other))
    return roles, picks, draw(st.booleans())


def _build(root, roles, picks, holder):
    """Make the files; ``(paths, targets, reasons)``: each output's path, the file it
    is (a token), and why the oracle refuses (empty: it must open)."""
    paths, targets, why = [], [], set()
    for i, ((option, kind), (pick, other)) in enumerate(zip(roles, picks)):
        path = os.path.join(root, "out%d%s" % (i, ".json" if kind == outputs.CHECKPOINT else
                                                 ".csv"))
        target = "new%d" % i
        if pick in ("symlink", "hardlink", "lock-of", "tmp-of") and i == 0:
            pick = "new"
        if pick == "empty":
            open(path, "wb").close()
            target = "file%d" % i
        elif pick == "data":
            with open(path, "wb") as f:
                f.write(TRACE)
            target = "data%d" % i
        elif pick == "symlink":
            os.symlink(paths[other], path)
            target = targets[other]
        elif pick == "hardlink":
            if os.path.exists(paths[other]) and not os.path.isdir(paths[other]):
                os.link(paths[other], path)
                target = targets[other]
            else:
                pick = "new"
        elif pick == "lock-of":
            path = paths[other] + outputs.LOCK_SUFFIX
            target = path
            if roles[other][1] == outputs.CHECKPOINT:
                why.add("collides")
        elif pick == "tmp-of":
            head, base = os.path.split(paths[other])
            path = os.path.join(head, "." + base + ".x1y2.tmp")
            target = path
            if roles[other][1] == outputs.CHECKPOINT:
                why.add("collides")
        elif pick == "directory":
            os.mkdir(path)
            why.add("not a file")
        elif pick == "fifo":
            os.mkfifo(path)
            why.add("not a file")
        elif pick == "held":
            with open(path, "wb") as f:
                f.write(TRACE)
            holder.add("--log", path, outputs.LOG, resume=True)
            target = "held%d" % i
            why.add("held")
        if pick in ("data", "held") or (pick in ("symlink", "hardlink") and
                                        targets[other].startswith(("data", "held"))):
            exists_full = True
        else:
            exists_full = False
        exists = pick in ("empty", "data", "held") or (
            pick in ("symlink", "hardlink") and not targets[other].startswith("new"))
        if kind == outputs.LOG and exists_full:
            why.add("data")  # refused unless resume: decided by the caller
        if kind == outputs.CHECKPOINT and exists:
            why.add("exists")
        paths.append(path)
        targets.append(target)
    if len(set(targets)) < len(targets):
        why.add("same file")
    return paths, targets, why


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(plan=plans())
def test_the_opener_refuses_exactly_what_is_not_the_runs_own(tmp_path_factory, plan):
    roles, picks, resume = plan
    root = str(tmp_path_factory.mktemp("outs"))
    holder = outputs.Outputs()
    paths, targets, why = _build(root, roles, picks, holder)
    holder.open()
    try:
        if resume:
            why -= {"data", "exists"}
        event("refused: " + ", ".join(sorted(why)) if why else "opened")
        before = _snapshot(root)
        outs = outputs.Outputs()
        items = [outs.add(option, path, kind, resume) for (option, kind), path in zip(roles, paths)]
        if why:
            with pytest.raises(OutputError) as e:
                outs.open()
            assert "\n" not in str(e.value) and len(str(e.value)) < 500
            assert _snapshot(root) == before, "a refused open changed the folder"
            return
        outs.open()
        try:
            inodes = set()
            for out in items:
                if out.kind == outputs.LOG:
                    prefix = before.get(out.path, ("file", b""))[1] or b""
                    out.file.write("x\n")
                    out.file.flush()
                    with open(out.path, "rb") as f:
                        assert f.read() == prefix + b"x\n"  # appended, never truncated
                    inodes.add(os.stat(out.path).st_ino)
                else:
                    assert os.path.exists(out.path + outputs.LOCK_SUFFIX)
                    inodes.add(os.stat(out.path + outputs.LOCK_SUFFIX).st_ino)
            assert len(inodes) == len(items)  # every output a file of its own
        finally:
            outs.close()
        for out in items:
            if out.kind == outputs.CHECKPOINT:
                assert not os.path.exists(out.path + outputs.LOCK_SUFFIX)
        for path, (kind, data) in before.items():  # what was there is still there
            now = _snapshot(root).get(path)
            assert now is not None, path
            if data is not None:
                assert now[1].startswith(data), path
    finally:
        holder.close()


def test_a_link_to_a_live_log_is_refused_and_the_log_untouched(tmp_path):
    live = tmp_path / "live.csv"
    first = outputs.Outputs()
    log = first.add("--log", str(live))
    first.open()
    log.file.write(TRACE.decode())
    log.file.flush()
    os.link(live, tmp_path / "hard.csv")
    os.symlink(live, tmp_path / "soft.csv")
    for name in ("hard.csv", "soft.csv", "live.csv"):
        second = outputs.Outputs()
        second.add("--log", str(tmp_path / name), resume=True)
        with pytest.raises(OutputError, match=r"in use by another run \(PID %d" % os.getpid()):
            second.open()
    assert live.read_bytes() == TRACE
    first.close()


def test_log_and_checkpoint_on_one_file_or_on_its_lock_are_refused(tmp_path):
    for log in ("x.json", "x.json.lock", ".x.json.abc.tmp"):
        outs = outputs.Outputs()
        outs.add("--log", str(tmp_path / log))
        outs.add("--checkpoint", str(tmp_path / "x.json"), outputs.CHECKPOINT)
        with pytest.raises(OutputError, match="same file|lock file|save temporary"):
            outs.open()
    assert os.listdir(tmp_path) == []


def test_a_fifo_a_directory_and_a_device_are_refused_without_blocking(tmp_path):
    os.mkfifo(tmp_path / "fifo")
    for path, expected in ((tmp_path / "fifo", "FIFO"), (tmp_path, "directory"),
                           ("/dev/null", "character device")):
        for kind in (outputs.LOG, outputs.CHECKPOINT):
            outs = outputs.Outputs()
            outs.add("--x", str(path), kind, resume=True)
            with pytest.raises(OutputError, match=expected):
                outs.open()


def test_paths_are_stored_relative_so_a_moved_folder_resumes(tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    recorded = outputs.relative(str(run / "logs" / "a.csv"), str(run / "ck.json"))
    assert recorded == os.path.join("logs", "a.csv")
    moved = tmp_path / "moved"
    os.rename(run, moved)
    assert outputs.resolve_recorded(recorded, str(moved / "ck.json")) == \
        os.path.realpath(moved / "logs" / "a.csv")
    assert outputs.resolve_recorded("/abs/a.csv", str(moved / "ck.json")) == "/abs/a.csv"


def test_a_document_never_replaces_a_live_or_finished_runs_file(tmp_path):
    live = tmp_path / "live.csv"
    held = outputs.Outputs()
    held.add("--log", str(live))
    held.open()
    os.symlink(live, tmp_path / "to-live.toml")
    for name in ("live.csv", "to-live.toml"):
        with pytest.raises(OutputError, match="in use by a run"):
            outputs.write_document("--out", str(tmp_path / name), "a = 1\n")
    held.close()
    live.write_bytes(TRACE)
    with pytest.raises(OutputError, match="a run's log or checkpoint"):
        outputs.write_document("--out", str(live), "a = 1\n")
    mine = tmp_path / "best.toml"
    mine.write_text("old\n")
    os.link(mine, tmp_path / "copy.toml")
    outputs.write_document("--out", str(mine), "new\n")
    assert mine.read_text() == "new\n" and (tmp_path / "copy.toml").read_text() == "old\n"
    assert sorted(os.listdir(tmp_path)) == ["best.toml", "copy.toml", "live.csv", "to-live.toml"]


def test_an_output_directory_is_held_through_any_name(tmp_path):
    first = outputs.Directory("--out", str(tmp_path / "out")).open()
    os.symlink(tmp_path / "out", tmp_path / "alias")
    with pytest.raises(OutputError, match="being written by another minitaxis command"):
        outputs.Directory("--out", str(tmp_path / "alias")).open()
    first.close()
    outputs.Directory("--out", str(tmp_path / "alias")).open().close()
    (tmp_path / "file").write_text("x")
    with pytest.raises(OutputError, match="expected a directory"):
        outputs.Directory("--out", str(tmp_path / "file")).open()


@given(st.lists(st.text(max_size=300), max_size=8, unique=True))
def test_names_from_files_become_safe_distinct_file_names(texts):
    names = outputs.unique_names(texts)
    assert len({n.lower() for n in names.values()}) == len(texts)
    for name in names.values():
        assert name and len(name) <= 100 and not name.startswith((".", "-"))
        assert "/" not in name and "\x00" not in name and name not in (".", "..")
        assert all(c.isascii() and (c.isalnum() or c in "._-") for c in name)
