"""Tuning a controller's settings by simulation: search spaces, one objective, Optuna, Dask.

``minitaxis tune`` (:mod:`minitaxis.cli.tune_cmd`) is a thin shell over this module.

Search spaces
-------------
A dimension is ``(name, low, high, scale)`` with scale ``"linear"``, ``"log"``
or ``"int"``, in the controller's own setting names (:mod:`sim.presets`). Each
controller's code declares its own (``SPACE`` in :mod:`minitaxis.motion`,
:mod:`minitaxis.baselines.random_walk`, :mod:`~minitaxis.baselines.extremum`,
:mod:`~minitaxis.baselines.braitenberg`); the thesis rule's is ``SPACE`` in
:mod:`minitaxis.params` (beside :class:`~minitaxis.Params`), each variant's
``SPACES[name]`` in :mod:`minitaxis.variants`, the decision interval's ``SPACE``
in :mod:`minitaxis.loop` (:data:`LEARNER_SPACE`, :data:`VARIANT_SPACES` and
:data:`LOOP_SPACE` here are the same objects under their old names).
:func:`default_space` assembles a controller's space.

The objective (:func:`score`), the same for every controller
-------------------------------------------------------------
Per scenario: the share of runs that reached the 1 m zone times the median
retention over the runs that arrived (0 when none arrived); the score is the
mean of that over the scenarios, minus ``TIE_WEIGHT`` (0.001) times the mean
over the scenarios of the arrival median as a fraction of the run's duration
(the median over all runs, a run that never arrived counting as the whole
duration). Higher is better: reaching and staying count, arriving sooner only
breaks near-ties (it moves the score by at most 0.001).

Trials
------
Every trial runs the same runs: each scenario from each start ``seeds`` times,
run ``k`` from start ``i`` with seed ``seed + i*seeds + k`` (the layout of
``minitaxis sim``/``compare``; tuning seeds default to :data:`DEFAULT_SEED`,
far from the evaluation seeds). The runs go through :func:`simulate`; a learner
trial with at least :data:`BATCH_MIN_RUNS` runs uses the batch engine (numpy),
which is faster from that size on (``tools/bench_tune.py``); the baselines
always run on the scalar engine.

Study
-----
Optuna's TPE sampler, seeded (on a resumed study with ``seed + trials already
in it``, so a resumed study never re-proposes its first points), with
ask-and-tell: only the tuning process talks to the storage; a trial's
simulation runs in this process (:class:`LocalExecutor`) or on Dask workers
(:class:`DaskExecutor`). A study records what it tunes (controller, space,
scenarios, seeds, duration, fixed settings) in its user attributes; resuming it
with other ones is refused (:class:`StudyMismatch`). Several tuners may share
one study at once, each running trial kept alive by a heartbeat
(:mod:`sim.study`); where trials run on Dask, :mod:`sim.cluster`.
"""

import math
import statistics
import time

from minitaxis import loop as loop_mod
from minitaxis import motion as motion_mod
from minitaxis import params as params_mod
from minitaxis import variants as variants_mod
from minitaxis.baselines import braitenberg, extremum, random_walk
from minitaxis.errors import BadParameter
from sim import cluster, presets
from sim.controllers import is_learner

__all__ = ["DEFAULT_SEED", "DEFAULT_STORAGE", "TIE_WEIGHT", "BATCH_MIN_RUNS", "LOOP_SPACE",
           "LEARNER_SPACE", "VARIANT_SPACES", "Dim", "default_space", "parse_space",
           "build_space", "score", "simulate", "evaluate", "Stopped", "StudyMismatch",
           "open_study", "optimize", "LocalExecutor", "DaskExecutor", "complete_trials",
           "best_settings"]

DEFAULT_SEED = 100000  # tuning seeds: far from the README's evaluation seeds (0 on)
DEFAULT_STORAGE = "sqlite:///minitaxis-tune.db"
TIE_WEIGHT = 0.001
BATCH_MIN_RUNS = 200  # learner runs per trial from which the batch engine is faster (bench_tune)
META_KEY = "minitaxis"

# Old names of the spaces, now declared beside their code (module docstring).
LOOP_SPACE = loop_mod.SPACE
LEARNER_SPACE = params_mod.SPACE
VARIANT_SPACES = variants_mod.SPACES
SCALES = ("linear", "log", "int")


class StudyMismatch(BadParameter):
    """An existing study was made for another controller, space, scenarios or runs."""


class Stopped(Exception):
    """The tuning was asked to stop (a signal) in the middle of a trial."""


class Dim:
    """One dimension of a search space."""

    __slots__ = ("name", "low", "high", "scale")

    def __init__(self, name, low, high, scale="linear"):
        if scale not in SCALES:
            raise BadParameter("scale %r of %s is unknown: expected one of %s"
                               % (scale, name, ", ".join(SCALES)))
        for v in (low, high):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise BadParameter("range of %s is invalid: %r is not a finite number"
                                   % (name, v))
        if not low < high:
            raise BadParameter("range %r:%r of %s is %s: expected LO < HI" % (
                low, high, name, "empty" if low == high else "inverted"))
        if scale == "log" and low <= 0:
            raise BadParameter("range %r:%r of %s is invalid for log: expected LO > 0"
                               % (low, high, name))
        if scale == "int":
            low, high = int(math.ceil(low)), int(math.floor(high))
            if not low < high:
                raise BadParameter("range of %s holds fewer than two integers" % name)
        self.name, self.low, self.high, self.scale = name, low, high, scale

    def as_list(self):
        return [self.name, self.low, self.high, self.scale]

    def suggest(self, trial):
        if self.scale == "int":
            return trial.suggest_int(self.name, self.low, self.high)
        return trial.suggest_float(self.name, float(self.low), float(self.high),
                                   log=self.scale == "log")

    def __repr__(self):
        return "Dim(%r, %r, %r, %r)" % (self.name, self.low, self.high, self.scale)


def default_space(controller):
    """``{name: Dim}``: ``controller``'s own search space (see the module docstring)."""
    from sim.controllers import check_controller

    check_controller(controller)
    rows = []
    if is_learner(controller):
        rows += LEARNER_SPACE
        if ":" in controller:
            rows += VARIANT_SPACES[controller.split(":", 1)[1]]
    own = {"random-walk": random_walk.SPACE, "extremum-seeking": extremum.SPACE,
           "braitenberg": braitenberg.SPACE}
    rows += own.get(controller, ())
    if presets.uses_motion(controller):
        rows += motion_mod.SPACE + LOOP_SPACE
    return dict((r[0], Dim(*r)) for r in rows)


def parse_space(text):
    """``"NAME=LO:HI[:log|linear|int]"`` -> :class:`Dim` (a :class:`BadParameter` if malformed)."""
    name, sep, rng = text.partition("=")
    parts = rng.split(":")
    if not sep or not name.strip() or len(parts) not in (2, 3):
        raise BadParameter("--space %r is malformed: expected NAME=LO:HI[:log|int]" % (text,))
    try:
        low, high = float(parts[0]), float(parts[1])
    except ValueError:
        raise BadParameter("--space %r is malformed: LO and HI must be numbers" % (text,))
    scale = parts[2].strip() if len(parts) == 3 else "linear"
    return Dim(name.strip(), low, high, scale)


def build_space(controller, overrides=(), fixed=None):
    """The default space of ``controller`` with ``overrides`` (Dims) replacing or adding
    dimensions (any own setting name), minus the names ``fixed`` sets."""
    space = default_space(controller)
    names = presets.own_names(controller)
    for dim in overrides:
        if dim.name not in names:
            raise BadParameter("unknown space name %r for %s: expected one of %s"
                               % (dim.name, controller, ", ".join(names)))
        check_ends(controller, dim)
        space[dim.name] = dim
    for name in fixed or {}:
        space.pop(name, None)
    if not space:
        raise BadParameter("nothing left to tune for %s: every dimension is fixed" % controller)
    return space


_PAIRS = {"turn_rate_min": "turn_rate_max", "turn_rate_max": "turn_rate_min"}


def check_ends(controller, dim):
    """BadParameter unless both ends of ``dim`` are valid values of its setting (the
    setting's own validator, as ``--param`` would check them): a range the setting cannot
    take is refused before any study is touched."""
    for end in (dim.low, dim.high):
        settings = {dim.name: end}
        if dim.name in _PAIRS:  # checked with its partner at the same value (min <= max)
            settings[_PAIRS[dim.name]] = end
        try:
            presets.full_settings(controller, settings)
        except BadParameter as e:
            raise BadParameter("--space %s=%g:%g%s is outside what %s takes: %s" % (
                dim.name, dim.low, dim.high, "" if dim.scale == "linear" else ":" + dim.scale,
                dim.name, e))


# -- one trial -------------------------------------------------------------------------------

def score(results, scenario_names, duration):
    """``(score, {scenario: summary})`` of one trial's results (see the module docstring)."""
    per = {}
    for name in scenario_names:
        mine = [r for r in results if r["scenario"] == name]
        arrived = [r for r in mine if r["arrival_s"] is not None]
        share = len(arrived) / len(mine)
        ret = statistics.median([r["retention"] for r in arrived]) if arrived else 0.0
        arrival = statistics.median([duration if r["arrival_s"] is None else r["arrival_s"]
                                     for r in mine])
        per[name] = {"runs": len(mine), "reached": len(arrived), "retention_median": ret,
                     "arrival_median_s": arrival, "score": share * ret}
    main = statistics.fmean(p["score"] for p in per.values())
    tie = statistics.fmean(p["arrival_median_s"] / duration for p in per.values())
    return main - TIE_WEIGHT * tie, per


_SCENARIOS = {}  # per process (a Dask worker builds each scenario once)


def _scenarios(specs):
    from sim.scenarios import scenario

    out = {}
    for name, settings in specs:
        key = (name, tuple(sorted(settings.items())))
        if key not in _SCENARIOS:
            _SCENARIOS[key] = scenario(name, **settings)
        out[name] = _SCENARIOS[key]
    return out


def engine_for(controller, runs):
    """``"batch"`` for a learner trial of at least :data:`BATCH_MIN_RUNS` runs when numpy is
    installed, else ``"scalar"``."""
    if is_learner(controller) and runs >= BATCH_MIN_RUNS:
        try:
            import numpy  # noqa: F401
        except ImportError:
            return "scalar"
        return "batch"
    return "scalar"


def simulate(controller, settings, scenario_specs, seeds, seed, duration, engine="scalar",
             stop=None):
    """The results of ``controller`` with own ``settings`` on every run of a trial.

    The one place tuning builds and runs simulations: the runs are
    ``minitaxis compare``'s (:func:`sim.presets.plan` over :func:`sim.compare.plan`,
    the same seed layout and controllers from :mod:`sim.controllers`), each run
    through :func:`sim.engine.simulate`, the one assembly point of a simulated run
    (the batch engine for a large learner trial). ``scenario_specs``:
    ``[(name, scenario settings)]``; ``stop``: a callable, true when the trial
    should stop (checked between runs; raises :class:`Stopped`).
    """
    from sim import compare
    from sim.engine import get_engine

    scens = _scenarios(scenario_specs)
    learner, motion, interval, baseline = presets.split(controller, settings)
    runs = presets.plan([controller], scens, seeds, seed, duration, interval, learner, motion,
                        dict(scenario_specs), {controller: baseline} if baseline else {})

    def check(done, total, run):
        if stop is not None and stop():
            raise Stopped()

    return compare.run_comparison(runs, scens, progress=check,
                                  engine=None if engine == "scalar" else get_engine(engine))


def evaluate(task, stop=None):
    """One trial: ``task`` (a plain dict, see :func:`make_task`) -> ``{"score", "scenarios",
    "seconds", "engine"}``. Runs wherever it is sent (this process or a Dask worker)."""
    t0 = time.perf_counter()
    specs = [(name, dict(s)) for name, s in task["scenarios"]]
    results = simulate(task["controller"], task["settings"], specs, task["seeds"],
                       task["seed"], task["duration"], task["engine"], stop)
    value, per = score(results, [n for n, _ in specs], task["duration"])
    return {"score": value, "scenarios": per, "seconds": time.perf_counter() - t0,
            "engine": task["engine"]}


def trial_settings(space, fixed, trial):
    """The own settings of a trial: ``fixed`` plus a value drawn per dimension (a drawn
    turn_rate_min above turn_rate_max is swapped, or set to the fixed one of the two)."""
    settings = dict(fixed)
    for dim in space.values():
        settings[dim.name] = dim.suggest(trial)
    lo, hi = settings.get("turn_rate_min"), settings.get("turn_rate_max")
    if lo is not None and hi is not None and lo > hi:
        if "turn_rate_min" in fixed:
            settings["turn_rate_max"] = lo
        elif "turn_rate_max" in fixed:
            settings["turn_rate_min"] = hi
        else:
            settings["turn_rate_min"], settings["turn_rate_max"] = hi, lo
    return settings


# -- the study -------------------------------------------------------------------------------

def study_meta(controller, space, scenario_specs, seeds, seed, duration, fixed):
    """What a study tunes, as stored in its user attributes (JSON-compatible)."""
    return {"controller": controller, "space": [d.as_list() for d in space.values()],
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration_s": float(duration), "fixed": dict(fixed)}


def _quiet_optuna():
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    # ask-and-tell with heartbeats is what sim.study does on purpose (its own heartbeat thread)
    warnings.filterwarnings("ignore", message="Heartbeat of storage is supposed to be used")
    return optuna


def check_storage(url):
    """An Optuna storage for ``url`` (heartbeats on, the file and its writability checked:
    :func:`sim.study.check_storage`); a bad one is a :class:`BadParameter` (one line)."""
    from sim import study as study_mod

    return study_mod.check_storage(url, DEFAULT_STORAGE)


def open_study(storage, name, meta, seed):
    """The study ``name`` (created if new), checked against ``meta``, with a TPE sampler
    seeded ``seed + len(trials)`` (modulo 2**32); trials a dead tuner left running (no
    heartbeat for :data:`sim.study.GRACE_S`) are marked failed, a live tuner's are left to
    it (:mod:`sim.study`: concurrent tuners share a study)."""
    from sim import study as study_mod

    return study_mod.open_study(storage, name, meta, seed, META_KEY)


def complete_trials(study):
    import optuna

    return study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.COMPLETE,))


def best_settings(study):
    """``(trial, own settings)`` of the best complete trial, or ``(None, None)``."""
    if not complete_trials(study):
        return None, None
    best = study.best_trial
    return best, dict(best.user_attrs["settings"])


# -- where trials run ------------------------------------------------------------------------

class _Pending:
    __slots__ = ("task", "outcome", "error")

    def __init__(self, task):
        self.task, self.outcome, self.error = task, None, None


class LocalExecutor:
    """Trials one at a time in this process; ``stop`` interrupts a trial between runs."""

    width = 1

    def __init__(self, stop=None):
        self.stop = stop

    def submit(self, task):
        return _Pending(task)

    def wait(self, pending, timeout):
        p = pending[0]
        try:
            p.outcome = evaluate(p.task, self.stop)
        except Exception as e:  # handed back to the loop, which records the trial as failed
            p.error = e
        return [p]

    def result(self, p):
        if p.error is not None:
            raise p.error
        return p.outcome

    def cancel(self, pending):
        pass

    def close(self):
        pass


class DaskExecutor:
    """Trials on a Dask cluster: a new ``LocalCluster`` of ``workers`` processes, or the
    existing one at ``scheduler`` (``tcp://HOST:PORT`` or ``tls://HOST:PORT``); as many
    trials in flight as it has worker threads. The workers only simulate
    (:func:`evaluate`); they never see the storage. Every wait on a remote scheduler is
    bounded by ``timeout`` seconds and ended by ``stop()`` (:mod:`sim.cluster`)."""

    def __init__(self, workers=None, scheduler=None, timeout=cluster.DEFAULT_TIMEOUT_S,
                 stop=None):
        self._cluster = None
        self.scheduler = scheduler
        if scheduler is not None:
            self.client = cluster.connect(scheduler, timeout, stop)
            try:
                self.width = cluster.wait_for_workers(self.client, scheduler, timeout, stop)
            except BaseException:
                self.client.close()
                raise
        else:
            self._cluster, self.client = cluster.local_cluster(workers)
            self.width = workers or 1

    def submit(self, task):
        return self.client.submit(evaluate, task, pure=False)

    def wait(self, pending, timeout):
        import asyncio

        from distributed import wait

        try:
            done, _ = wait(pending, timeout=timeout, return_when="FIRST_COMPLETED")
        except (TimeoutError, asyncio.TimeoutError):
            return []
        return list(done)

    def result(self, fut):
        return fut.result()

    def cancel(self, pending):
        if pending:
            try:
                self.client.cancel(pending)
            except Exception:  # the scheduler is gone: nothing left to cancel
                pass

    def close(self):
        try:
            self.client.close(timeout=5)
        finally:
            if self._cluster is not None:
                self._cluster.close(timeout=10)


def make_task(controller, settings, scenario_specs, seeds, seed, duration):
    """The plain dict :func:`evaluate` takes (picklable, sent to workers)."""
    runs = seeds * sum(len(s.starts) for s in _scenarios(scenario_specs).values())
    return {"controller": controller, "settings": dict(settings),
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration": float(duration), "engine": engine_for(controller, runs)}


def optimize(study, trials, space, fixed, task_of, executor, stop=None, progress=None,
             max_failures=3, say=None):
    """Ask and tell until ``study`` holds ``trials`` complete trials (or ``stop()``).

    ``task_of(settings)`` -> the task of a trial; ``progress(done, trials, study)`` after
    each complete trial. A trial interrupted by ``stop`` or lost with its worker is told
    failed (it never counts towards ``trials``); ``max_failures`` failed trials in a row
    raise the last error. Other tuners may work on the same study meanwhile
    (:mod:`sim.study`): the complete trials are counted in the storage, each running trial
    of this tuner has a heartbeat, and a trial another tuner ended is dropped with a line
    to ``say``. Returns the number of complete trials.
    """
    import optuna

    from sim.study import Heartbeats

    fail = optuna.trial.TrialState.FAIL
    done = len(complete_trials(study))
    inflight = {}
    failures = 0

    def tell(trial, *args, attrs=(), **kwargs):
        try:
            for key, value in attrs:
                trial.set_user_attr(key, value)
            study.tell(trial, *args, **kwargs)
        except optuna.exceptions.UpdateFinishedTrialError:
            if say is not None:
                say("trial %d was ended by another tuner of the study (no heartbeat for %d s):"
                    " its result is dropped" % (trial.number, _grace()))
            return False
        return True

    beats = Heartbeats(study)
    try:
        while done < trials and not (stop is not None and stop()):
            while done + len(inflight) < trials and len(inflight) < executor.width:
                trial = study.ask()
                beats.add(trial)
                settings = trial_settings(space, fixed, trial)
                trial.set_user_attr("settings", settings)
                inflight[executor.submit(task_of(settings))] = trial
            for fut in executor.wait(list(inflight), timeout=0.25):
                trial = inflight.pop(fut)
                beats.discard(trial)
                try:
                    out = executor.result(fut)
                except Stopped:
                    tell(trial, state=fail)
                    continue
                except Exception:
                    tell(trial, state=fail)
                    failures += 1
                    if failures >= max_failures:
                        raise
                    continue
                failures = 0
                attrs = [(key, out[key]) for key in ("scenarios", "seconds", "engine")]
                if tell(trial, out["score"], attrs=attrs) and progress is not None:
                    progress(len(complete_trials(study)), trials, study)
            done = len(complete_trials(study))  # this tuner's and any other's
    finally:
        beats.close()
        executor.cancel(list(inflight))
        for trial in inflight.values():
            tell(trial, state=fail)
    return done


def _grace():
    from sim.study import GRACE_S

    return GRACE_S
