"""The tuning study: Optuna's seeded TPE sampler, ask and tell, a storage that resumes.

Only the tuning process talks to the storage; a trial's simulation runs where
the executor sends it (:mod:`sim.tune.executors`). A study records what it
tunes (controller, space, scenarios, seeds, duration, fixed settings, the
engine and ``k``, the trials evaluated per batch) in its user attributes;
resuming it with other ones is refused (:class:`StudyMismatch`). On a resumed
study the sampler is seeded with ``seed + trials already in it``, so a resumed
study never re-proposes its first points; with ``k > 1`` it runs with Optuna's
constant liar, so the ``k`` points of one batch spread out.
"""

from minitaxis.errors import BadParameter
from sim.tune.objective import Stopped
from sim.tune.space import trial_settings

__all__ = ["DEFAULT_STORAGE", "META_KEY", "StudyMismatch", "study_meta", "check_storage",
           "open_study", "complete_trials", "best_settings", "optimize"]

DEFAULT_STORAGE = "sqlite:///minitaxis-tune.db"
META_KEY = "minitaxis"


class StudyMismatch(BadParameter):
    """An existing study was made for another controller, space, scenarios or runs."""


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
