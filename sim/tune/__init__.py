"""Tuning a controller's settings by simulation: search spaces, one objective, Optuna, Dask.

``minitaxis tune`` (:mod:`minitaxis.cli.tune_cmd`) is a thin shell over this package,
one module per job:

=============== ====================================================================
module          job
=============== ====================================================================
``space``       search spaces: :class:`Dim`, a controller's default space, ``--space``
``objective``   the runs of one trial and how they are judged (the objective and its
                constraints), the same for every controller
``starts``      tuning's random starts: never an evaluation's
``heldout``     the held-out suite's rooms: never a tuning room
``dominance``   when a controller's code defaults dominate a preset, room by room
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
from sim.tune.objective import (BATCH_MIN_RUNS, BATCH_ROBOTS, DEFAULT_MIN_REACH,
                                DEFAULT_MIN_RETENTION, DEFAULT_OBJECTIVE, DEFAULT_SEED, DIRECTIONS,
                                ENGINES, MAX_BATCH_TRIALS, OBJECTIVES, STARTS, TIE_WEIGHT, Stopped,
                                batch_trials, check_objective, check_rooms,
                                check_seed, default_engine, engine_for,
                                evaluate, evaluate_many, judge, make_task, plan_trial, rank_key,
                                runs_per_trial, score, simulate)
from sim.tune.space import Dim, build_space, default_space, parse_space, trial_settings
from sim.tune.study import (DEFAULT_STORAGE, META_KEY, StudyMismatch, best_settings,
                            best_trial, check_storage, close_storage, complete_trials,
                            storage_file,
                            enqueue_defaults, open_study, optimize, study_meta, violation)

__all__ = ["DEFAULT_SEED", "DEFAULT_STORAGE", "TIE_WEIGHT", "BATCH_MIN_RUNS", "META_KEY",
           "SCALES", "Dim", "default_space", "parse_space", "build_space", "trial_settings",
           "score", "judge", "check_objective", "check_seed", "check_rooms", "rank_key",
           "OBJECTIVES", "DEFAULT_OBJECTIVE",
           "DEFAULT_MIN_REACH", "DEFAULT_MIN_RETENTION", "DIRECTIONS", "STARTS",
           "engine_for", "simulate", "evaluate", "make_task", "Stopped",
           "StudyMismatch", "study_meta", "check_storage", "close_storage", "storage_file",
           "open_study",
           "optimize", "complete_trials", "enqueue_defaults", "best_trial", "best_settings",
           "violation", "LocalExecutor", "DaskExecutor",
           "BatchExecutor", "BATCH_ROBOTS", "MAX_BATCH_TRIALS", "ENGINES", "batch_trials",
           "default_engine", "evaluate_many", "plan_trial", "runs_per_trial"]
