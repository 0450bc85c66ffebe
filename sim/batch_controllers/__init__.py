"""Batch forms of every controller: N robots of one controller kind in numpy arrays.

The batch engine (:mod:`sim.batch`) drives one *batch controller* per group of
robots whose arithmetic is the same (the controller kind, and for the learner
its variant switches); every number a controller has (the learner's
parameters, the motion's, a baseline's own settings) may differ from robot to
robot. Each form makes, fed the same readings and the same uniforms, the same
decisions as its scalar controller, bit for bit (``tests/test_batch_exact.py``
and ``tests/test_batch_controllers.py`` replay them through the scalar ones).

The interface (:class:`BatchController`)
----------------------------------------

Each registry entry's ``batch`` (:mod:`minitaxis.controllers`) names its form;
the engine finds a job's form there and nowhere else.

=================================== ============================================
``Form.prepare(jobs)``              per job, what the form is built from, validated
                                    by the scalar controller's own factory (the
                                    registry's ``build``; the learner's: its
                                    :class:`~minitaxis.Params`), once per setting
``Form.group_key(job, prepared)``   jobs of one form with equal keys may share one
                                    batch (the learner: its variant switches)
``Form(jobs, prepared, slots)``     one robot per :class:`sim.engine.Job`;
                                    ``slots``: the most decisions any robot takes
``uses_words``                      True when :meth:`decide` reads the decision
                                    uniforms (:class:`sim.batch_rng.Words`)
``pair``                            None, or the two-sensor geometry
                                    (:class:`sim.stereo.StereoModel`): the reading
                                    is then ``(left, right)``
``may_overflow``                    the command may come out non-finite from
                                    finite readings (the engine checks it)
``within_limits``                   every finite command is within the Create 3
                                    limits (the engine need not clip it)
``decide(reading, words, first,``   one decision for every robot but ``skip``
``skip=None) -> (v, w)``            (indices that do not decide: a bump; their
                                    state is left as it was); ``first``: this is
                                    every robot's first decision
``phase, state, action, reward``    per-robot logging arrays after the decision
``steps``                           decisions taken, per robot
``shrink(m)``                       keep robots ``[:m]`` (the engine sorts the
                                    robots by run length, longest first, and
                                    drops those whose run has ended)
``record()``                        the per-robot values the exactness tests
                                    replay (a dict of arrays)
``decide_fast(reading, words,``     :meth:`decide` on the form's compiled loop
``first, skipped)``                 (:mod:`sim.batch_kernel`; ``skipped`` a bool
                                    mask or None), where ``has_loop``: the same
                                    IEEE operations in the same order, so the
                                    same decisions and commands bit for bit
=================================== ============================================
"""

import numpy as np

from minitaxis import controllers as registry

__all__ = ["BatchController", "DrivingForm", "form", "per_robot", "distinct", "settings_key",
           "scalar_controllers"]


def form(name: str):
    """The batch form (a :class:`BatchController` subclass) of controller ``name``: its
    registry entry's ``batch``; ``BadParameter`` when it has none (or the name is
    unknown)."""
    entry = registry.get(name)
    found = entry.batch_form()
    if found is None:
        from minitaxis.errors import BadParameter

        raise BadParameter("controller %s has no batch form: run it on the scalar engine"
                           % (name,))
    return found


def per_robot(values):
    """One float per robot: a Python float when all are bitwise equal (cheaper), else an
    array."""
    arr = np.array(values, dtype=np.float64)
    bits = arr.view(np.uint64)
    if len(bits) and (bits == bits[0]).all():
        return float(arr[0])
    return arr


def distinct(items, key):
    """``(uniq, index)``: the distinct ``key(item)`` values in first-seen order, and per
    item the position of its value (robots usually share a few settings)."""
    seen = {}
    uniq = []
    index = np.empty(len(items), dtype=np.int64)
    for i, item in enumerate(items):
        k = key(item)
        pos = seen.get(k)
        if pos is None:
            pos = seen[k] = len(uniq)
            uniq.append(item)
        index[i] = pos
    return uniq, index


def floats_of(obj, names, n):
    """``obj``'s per-robot settings ``names`` (each a float or an array) as float64 arrays of
    its ``n`` running robots, for the compiled loops (made again when robots were dropped)."""
    cache = obj.__dict__.setdefault("_floats_of", {})
    out = []
    for name in names:
        a = cache.get(name)
        if a is None or a.shape[0] != n:
            v = getattr(obj, name)
            a = cache[name] = np.full(n, v) if isinstance(v, float) else \
                np.ascontiguousarray(v[:n], dtype=np.float64)
        out.append(a)
    return out


def settings_key(settings):
    """A hashable key of a settings mapping (values by ``repr``)."""
    if not settings:
        return ()
    return tuple(sorted((k, repr(v)) for k, v in dict(settings).items()))


def scalar_controllers(jobs):
    """One scalar controller per job, built by its registry entry from the job's settings
    (over its variant) and motion settings: the scalar engine's factory, so the one
    validator of both engines. Built once per distinct setting."""
    from minitaxis.motion import Motion

    uniq, index = distinct(jobs, lambda j: (j.controller, settings_key(j.controller_settings),
                                            settings_key(j.motion_settings)))
    built = [registry.get(j.controller).build(None, Motion(None, **dict(j.motion_settings)),
                                              dict(j.controller_settings)) for j in uniq]
    return [built[i] for i in index.tolist()]


class BatchController:
    """Base of the batch forms: per-robot arrays, skipping and shrinking (see the module
    docstring). A subclass lists its per-robot state arrays in ``_STATE`` and its
    per-robot settings (floats or arrays) in ``_SETTINGS`` and implements :meth:`_decide`."""

    uses_words = False
    pair = None
    may_overflow = False
    within_limits = True
    has_loop = False  # decide_fast exists (the compiled loop)
    _STATE = ()
    _SETTINGS = ()

    @classmethod
    def prepare(cls, jobs):
        """Per job, the scalar controller (:func:`scalar_controllers`)."""
        return scalar_controllers(jobs)

    @classmethod
    def group_key(cls, job, prepared=None):
        """Nothing beyond the form itself splits a batch."""
        return ()

    def __init__(self, jobs, prepared=None, slots=None):
        self.n = len(jobs)
        self.steps = np.zeros(self.n, dtype=np.int64)

    def _prepared(self, jobs, prepared):
        return self.prepare(jobs) if prepared is None else list(prepared)

    def decide(self, reading, words, first, skip=None):
        """One decision (see the module docstring); returns ``(v, w)``."""
        if skip is None:
            v, w = self._decide(reading, words, first)
        else:
            saved = [(name, getattr(self, name)[skip].copy()) for name in self._STATE]
            steps = self.steps[skip].copy()
            reading = self._neutral(reading, skip)
            v, w = self._decide(reading, words, first)
            for name, values in saved:
                getattr(self, name)[skip] = values
            self.steps[skip] = steps
        return v, w

    @staticmethod
    def _neutral(reading, skip):
        """``reading`` with the skipped robots' entries set to a harmless finite value."""
        if isinstance(reading, tuple):
            return tuple(BatchController._neutral(r, skip) for r in reading)
        reading = np.array(reading, dtype=np.float64)
        reading[skip] = 1.0
        return reading

    def shrink(self, m):
        """Keep robots ``[:m]``."""
        for name in self._STATE + ("steps",):
            setattr(self, name, getattr(self, name)[:m])
        for name in self._SETTINGS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                setattr(self, name, value[:m])
        self.n = m

    def record(self):
        return {}

    def _floats(self, *names):
        """The per-robot settings ``names`` as float64 arrays (:func:`floats_of`)."""
        return floats_of(self, names, self.n)

    def _skipped(self, skipped):
        """``skipped`` as a bool array of the running robots (all False for None)."""
        if skipped is not None:
            return skipped
        none = self.__dict__.get("_none")
        if none is None or none.shape[0] != self.n:
            none = self._none = np.zeros(self.n, dtype=bool)
        return none


class DrivingForm:
    """Mixin of the batch forms that always drive at their ``speed`` (extremum seeking,
    Braitenberg): phase 1, action 0 and reward 0 logged, ``state = 2 + r`` with ``r`` the
    compared value rising (``_rose``), and the speed command kept in one array."""

    def _driving_state(self):
        self.prev = np.zeros(self.n)
        self.state = np.full(self.n, 2, dtype=np.int8)
        self.phase = np.ones(self.n, dtype=np.int8)
        self.action = np.zeros(self.n, dtype=np.int8)
        self.reward = np.zeros(self.n)
        self._v = None  # the speed command, one per robot (the world never writes it)

    def _rose(self, value, first):
        """Log ``state = 2 + (value > previous)`` (2 at the first decision), keep ``value``,
        count the decision; the speed command."""
        self.state = np.full(self.n, 2, dtype=np.int8) if first else \
            (value > self.prev).view(np.int8) + np.int8(2)
        self.prev = value
        self.steps += 1
        v = self._v
        if v is None or len(v) != self.n:
            v = self._v = np.full(self.n, self.speed) if isinstance(self.speed, float) \
                else np.array(self.speed)
        return v

    def shrink(self, m):
        super().shrink(m)
        self.phase = self.phase[:m]
        self.action = self.action[:m]
        self.reward = self.reward[:m]
