"""Tuning a controller's settings by simulation: search spaces, one objective, Optuna, Dask.

``minitaxis tune`` (:mod:`minitaxis.cli.tune_cmd`) is a thin shell over this package,
one module per job:

=============== ====================================================================
module          job
=============== ====================================================================
``space``       search spaces: :class:`Dim`, a controller's default space, ``--space``
``objective``   the runs of one trial and their score, the same for every controller
``study``       the Optuna study: seeded TPE, ask and tell, a storage that resumes and
                that concurrent tuners share (heartbeats)
``executors``   where trials run: this process (one at a time, or k as one batch of the
                batch engine) or a Dask cluster
``cluster``     Dask: a local cluster without a dashboard, a scheduler reached with
                bounded waits, and what securing one means
=============== ====================================================================

The names below are the package's API (each defined in the module that has its job).
"""

from minitaxis.setting import SCALES
from sim.tune.executors import BatchExecutor, DaskExecutor, LocalExecutor
from sim.tune.objective import (BATCH_MIN_RUNS, BATCH_ROBOTS, DEFAULT_SEED, ENGINES,
                                MAX_BATCH_TRIALS, TIE_WEIGHT, Stopped, batch_trials,
                                default_engine, engine_for, evaluate, evaluate_many, make_task,
                                plan_trial, runs_per_trial, score, simulate)
from sim.tune.space import Dim, build_space, default_space, parse_space, trial_settings
from sim.tune.study import (DEFAULT_STORAGE, META_KEY, StudyMismatch, best_settings,
                            check_storage, close_storage, complete_trials, open_study,
                            optimize, study_meta)

__all__ = ["DEFAULT_SEED", "DEFAULT_STORAGE", "TIE_WEIGHT", "BATCH_MIN_RUNS", "META_KEY",
           "SCALES", "Dim", "default_space", "parse_space", "build_space", "trial_settings",
           "score", "engine_for", "simulate", "evaluate", "make_task", "Stopped",
           "StudyMismatch", "study_meta", "check_storage", "close_storage", "open_study", "optimize",
           "complete_trials", "best_settings", "LocalExecutor", "DaskExecutor",
           "BatchExecutor", "BATCH_ROBOTS", "MAX_BATCH_TRIALS", "ENGINES", "batch_trials",
           "default_engine", "evaluate_many", "plan_trial", "runs_per_trial"]
