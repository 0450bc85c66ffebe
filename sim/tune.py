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
far from the evaluation seeds). The runs go through :func:`simulate` on the
study's engine: ``"batch"`` (the default where numpy is installed) or
``"scalar"`` (the reference).

On the batch engine :class:`BatchExecutor` evaluates ``k`` trials at once: it
asks Optuna for ``k`` trials, runs all their runs as one batch (``k`` x
runs-per-trial robots, each with its trial's settings and interval) and tells
Optuna the ``k`` results. ``k`` (:func:`batch_trials`: enough trials to fill
:data:`BATCH_ROBOTS` robots, at most :data:`MAX_BATCH_TRIALS`) is recorded in
the study, so the same command gives the same study; TPE then runs with
Optuna's constant liar, so the ``k`` points of one batch spread out.

Study
-----
Optuna's TPE sampler, seeded (on a resumed study with ``seed + trials already
in it``, so a resumed study never re-proposes its first points), with
ask-and-tell: only the tuning process talks to the storage; a trial's
simulation runs in this process (:class:`LocalExecutor`) or on Dask workers
(:class:`DaskExecutor`). A study records what it tunes (controller, space,
scenarios, seeds, duration, fixed settings, engine and ``k``) in its user
attributes; resuming it with other ones is refused (:class:`StudyMismatch`).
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
from sim import presets
from sim.controllers import is_learner

__all__ = ["DEFAULT_SEED", "DEFAULT_STORAGE", "TIE_WEIGHT", "BATCH_MIN_RUNS", "BATCH_ROBOTS",
           "MAX_BATCH_TRIALS", "batch_trials", "BatchExecutor", "evaluate_many", "LOOP_SPACE",
           "LEARNER_SPACE", "VARIANT_SPACES", "Dim", "default_space", "parse_space",
           "build_space", "score", "simulate", "evaluate", "Stopped", "StudyMismatch",
           "open_study", "optimize", "LocalExecutor", "DaskExecutor", "complete_trials",
           "best_settings"]

DEFAULT_SEED = 100000  # tuning seeds: far from the README's evaluation seeds (0 on)
DEFAULT_STORAGE = "sqlite:///minitaxis-tune.db"
TIE_WEIGHT = 0.001
BATCH_MIN_RUNS = 200  # learner runs per trial from which the batch engine is faster (bench_tune)
BATCH_ROBOTS = 1000  # robots per batch of trials: the engine's cost per robot is flat from here
MAX_BATCH_TRIALS = 16  # at most this many trials per batch: TPE still learns between batches
META_KEY = "minitaxis"
ENGINES = ("scalar", "batch")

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
        space[dim.name] = dim
    for name in fixed or {}:
        space.pop(name, None)
    if not space:
        raise BadParameter("nothing left to tune for %s: every dimension is fixed" % controller)
    return space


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
    installed, else ``"scalar"`` (the choice of one trial at a time; :func:`default_engine`
    is tune's default)."""
    if is_learner(controller) and runs >= BATCH_MIN_RUNS:
        return default_engine()
    return "scalar"


def default_engine():
    """``"batch"`` where numpy is installed, else ``"scalar"``."""
    from sim.compare import default_engine as compare_default

    return compare_default()


def batch_trials(runs_per_trial, trials=None):
    """``k``, the trials one batch evaluates: enough to fill :data:`BATCH_ROBOTS` robots,
    at least 1, at most :data:`MAX_BATCH_TRIALS` (and ``trials``)."""
    k = max(1, min(MAX_BATCH_TRIALS, -(-BATCH_ROBOTS // max(1, runs_per_trial))))
    return k if trials is None else max(1, min(k, trials))


def plan_trial(controller, settings, scenario_specs, seeds, seed, duration):
    """``(runs, scenarios)`` of one trial: ``minitaxis compare``'s runs
    (:func:`sim.presets.plan`) of ``controller`` with own ``settings``."""
    scens = _scenarios(scenario_specs)
    learner, motion, interval, baseline = presets.split(controller, settings)
    runs = presets.plan([controller], scens, seeds, seed, duration, interval, learner, motion,
                        dict(scenario_specs), {controller: baseline} if baseline else {})
    return runs, scens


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

    runs, scens = plan_trial(controller, settings, scenario_specs, seeds, seed, duration)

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


def evaluate_many(tasks, stop=None):
    """Several trials at once on the batch engine: every run of every task in one call of
    the engine (one batch per controller kind and scenario), then each task scored as
    :func:`evaluate` scores it; the outcomes in order (a trial with a run that failed:
    the :class:`sim.batch.RunFailed` instead, the other trials keep their outcomes)."""
    from sim.engine import get_engine

    t0 = time.perf_counter()
    if stop is not None and stop():
        raise Stopped()
    jobs, spans, plans = [], [], []
    for task in tasks:
        specs = [(name, dict(s)) for name, s in task["scenarios"]]
        runs, _ = plan_trial(task["controller"], task["settings"], specs, task["seeds"],
                             task["seed"], task["duration"])
        spans.append((len(jobs), len(jobs) + len(runs)))
        plans.append((specs, runs))
        jobs += [r.job for r in runs]
    from sim.batch import RunFailed

    failure = None
    try:
        results = get_engine("batch")(jobs)
    except RunFailed as e:  # only the trials with a failed run fail
        results, failure = e.results, e
    seconds = (time.perf_counter() - t0) / max(1, len(tasks))
    out = []
    for task, (lo, hi), (specs, runs) in zip(tasks, spans, plans):
        if any(r is None for r in results[lo:hi]):
            out.append(failure)
            continue
        mine = [dict(r, controller=run.controller) for r, run in zip(results[lo:hi], runs)]
        value, per = score(mine, [n for n, _ in specs], task["duration"])
        out.append({"score": value, "scenarios": per, "seconds": seconds, "engine": "batch"})
    return out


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

def study_meta(controller, space, scenario_specs, seeds, seed, duration, fixed, engine="scalar",
               batch=1):
    """What a study tunes, as stored in its user attributes (JSON-compatible): the engine
    and ``batch`` (``k``, trials per batch) too, since both change what a seed gives."""
    return {"controller": controller, "space": [d.as_list() for d in space.values()],
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration_s": float(duration), "fixed": dict(fixed),
            "engine": engine, "batch_trials": int(batch)}


def _quiet_optuna():
    import warnings

    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def check_storage(url):
    """An Optuna storage for ``url``; a bad URL is a :class:`BadParameter` (one line)."""
    optuna = _quiet_optuna()
    if not isinstance(url, str) or "://" not in url:
        raise BadParameter("storage %r is invalid: expected a database URL such as %s"
                           % (url, DEFAULT_STORAGE))
    try:
        return optuna.storages.RDBStorage(url)
    except Exception as e:  # SQLAlchemy and Optuna raise many kinds; all are a bad URL here
        first = (str(e).strip().splitlines() or [type(e).__name__])[0]
        raise BadParameter("storage %r cannot be opened: %s" % (url, first))


def open_study(storage, name, meta, seed):
    """The study ``name`` (created if new), checked against ``meta``, with a TPE sampler
    seeded ``seed + len(trials)`` (modulo 2**32), with the constant liar when ``meta``
    evaluates several trials per batch; trials a killed tuner left running are marked
    failed."""
    optuna = _quiet_optuna()
    try:
        study = optuna.load_study(study_name=name, storage=storage)
    except KeyError:
        study = None
    if study is not None:
        old = study.user_attrs.get(META_KEY)
        if old != meta:
            diff = sorted(k for k in meta if old is None or old.get(k) != meta.get(k))
            raise StudyMismatch("study %r in this storage was made with other %s: choose "
                                "another --study, or the same options" % (name, ", ".join(diff)))
    else:
        study = optuna.create_study(study_name=name, storage=storage, direction="maximize")
        study.set_user_attr(META_KEY, meta)
    running = study.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,))
    for t in running:
        study.tell(t.number, state=optuna.trial.TrialState.FAIL)
    # Optuna takes seeds in [0, 2**32): any tuning seed (negative, or huge) is folded there
    liar = int(meta.get("batch_trials", 1)) > 1
    study.sampler = optuna.samplers.TPESampler(seed=(seed + len(study.trials)) % 2 ** 32,
                                               constant_liar=liar)
    return study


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


class BatchExecutor(LocalExecutor):
    """``k`` trials at a time in this process, all their runs in one batch of the batch
    engine (:func:`evaluate_many`); ``stop`` is checked before each batch."""

    def __init__(self, k, stop=None):
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise BadParameter("k=%r is invalid: expected trials per batch >= 1" % (k,))
        super().__init__(stop)
        self.width = k

    def wait(self, pending, timeout):
        try:
            outcomes = evaluate_many([p.task for p in pending], self.stop)
        except Exception as e:  # handed back to the loop, which records the trials as failed
            for p in pending:
                p.error = e
        else:
            for p, outcome in zip(pending, outcomes):
                if isinstance(outcome, Exception):
                    p.error = outcome
                else:
                    p.outcome = outcome
        return list(pending)


class DaskExecutor:
    """Trials on a Dask cluster: a new ``LocalCluster`` of ``workers`` processes, or the
    existing one at ``scheduler`` (``tcp://HOST:PORT``); as many trials in flight as it has
    workers. The workers only simulate (:func:`evaluate`); they never see the storage."""

    def __init__(self, workers=None, scheduler=None, timeout=20):
        from distributed import Client, LocalCluster

        self._cluster = None
        if scheduler is not None:
            self.client = Client(scheduler, timeout=timeout)
        else:
            self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1,
                                         processes=True, dashboard_address=None)
            self.client = Client(self._cluster)
        self.width = max(1, len(self.client.scheduler_info().get("workers", {})) or (workers or 1))

    def submit(self, task):
        return self.client.submit(evaluate, task, pure=False)

    def wait(self, pending, timeout):
        from distributed import wait

        try:
            done, _ = wait(pending, timeout=timeout, return_when="FIRST_COMPLETED")
        except Exception:  # distributed raises a TimeoutError of its own kind
            return []
        return list(done)

    def result(self, fut):
        return fut.result()

    def cancel(self, pending):
        if pending:
            self.client.cancel(pending)

    def close(self):
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def runs_per_trial(scenario_specs, seeds):
    """The number of runs of one trial."""
    return seeds * sum(len(s.starts) for s in _scenarios(scenario_specs).values())


def make_task(controller, settings, scenario_specs, seeds, seed, duration, engine=None):
    """The plain dict :func:`evaluate` takes (picklable, sent to workers); ``engine`` None:
    :func:`engine_for` the trial's size."""
    if engine is None:
        engine = engine_for(controller, runs_per_trial(scenario_specs, seeds))
    return {"controller": controller, "settings": dict(settings),
            "scenarios": [[n, dict(s)] for n, s in scenario_specs], "seeds": seeds,
            "seed": seed, "duration": float(duration), "engine": engine}


def optimize(study, trials, space, fixed, task_of, executor, stop=None, progress=None,
             max_failures=3):
    """Ask and tell until ``study`` holds ``trials`` complete trials (or ``stop()``).

    ``task_of(settings)`` -> the task of a trial; ``progress(done, trials, study)`` after
    each complete trial. A trial interrupted by ``stop`` or lost with its worker is told
    failed (it never counts towards ``trials``); ``max_failures`` failed trials in a row
    raise the last error. Returns the number of complete trials.
    """
    import optuna

    fail = optuna.trial.TrialState.FAIL
    done = len(complete_trials(study))
    inflight = {}
    failures = 0
    try:
        while done < trials and not (stop is not None and stop()):
            while done + len(inflight) < trials and len(inflight) < executor.width:
                trial = study.ask()
                settings = trial_settings(space, fixed, trial)
                trial.set_user_attr("settings", settings)
                inflight[executor.submit(task_of(settings))] = trial
            for fut in executor.wait(list(inflight), timeout=0.25):
                trial = inflight.pop(fut)
                try:
                    out = executor.result(fut)
                except Stopped:
                    study.tell(trial, state=fail)
                    continue
                except Exception:
                    study.tell(trial, state=fail)
                    failures += 1
                    if failures >= max_failures:
                        raise
                    continue
                failures = 0
                trial.set_user_attr("scenarios", out["scenarios"])
                trial.set_user_attr("seconds", out["seconds"])
                trial.set_user_attr("engine", out["engine"])
                study.tell(trial, out["score"])
                done += 1
                if progress is not None:
                    progress(done, trials, study)
    finally:
        executor.cancel(list(inflight))
        for trial in inflight.values():
            study.tell(trial, state=fail)
    return done
