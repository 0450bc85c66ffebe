""":class:`minitaxis.motion.Motion` for N robots (same arithmetic, bit for bit)."""

import sys

import numpy as np

from minitaxis.motion import Motion
from sim.batch_controllers import distinct, floats_of, per_robot, settings_key

__all__ = ["BatchMotion", "motions", "PhaseForm"]

_SIGNS = np.array([-1.0, 1.0])


def motions(jobs):
    """One validated :class:`~minitaxis.motion.Motion` per job (built once per setting)."""
    uniq, index = distinct(jobs, lambda j: settings_key(j.motion_settings))
    built = [Motion(None, **dict(j.motion_settings)) for j in uniq]
    return [built[i] for i in index.tolist()]


class BatchMotion:
    """``BatchMotion(motions)``: one validated :class:`~minitaxis.motion.Motion` per robot
    (its settings are used; its random source is not). :meth:`command` turns phases and
    the two uniforms into ``(v, w)``."""

    _SETTINGS = ("active_speed", "heading_noise", "passive_speed", "turn_rate_min", "turn_span")

    def __init__(self, motions):
        motions = list(motions)
        self.active_speed = per_robot([m.active_speed for m in motions])
        self.heading_noise = per_robot([m.heading_noise for m in motions])
        self.passive_speed = per_robot([m.passive_speed for m in motions])
        self.turn_rate_min = per_robot([m.turn_rate_min for m in motions])
        self.turn_span = per_robot([m.turn_rate_max - m.turn_rate_min for m in motions])

    def _get(self, name, idx):
        p = getattr(self, name)
        return p if idx is None or isinstance(p, float) else p[idx]

    def shrink(self, m):
        """Keep robots ``[:m]``."""
        for name in self._SETTINGS:
            value = getattr(self, name)
            if isinstance(value, np.ndarray):
                setattr(self, name, value[:m])

    def command(self, phase, u_rate, sign_coin, idx=None):
        """``(v, w)`` per robot: active ``(active_speed, heading_noise (2 u_rate - 1))``,
        passive ``(passive_speed, +-(turn_rate_min + (max - min) u_rate))``, ``+`` when
        ``u_sign < 0.5`` (``sign_coin``)."""
        run_w = np.multiply(u_rate, 2.0)  # heading_noise * (2 u - 1), in place
        run_w -= 1.0
        run_w *= self._get("heading_noise", idx)
        turn_w = np.multiply(u_rate, self._get("turn_span", idx))  # min + (max - min) u
        turn_w += self._get("turn_rate_min", idx)
        turn_w *= _SIGNS.take(sign_coin.view(np.int8))  # +-rate, exactly
        run_v, turn_v = self._get("active_speed", idx), self._get("passive_speed", idx)
        if isinstance(run_v, float) and isinstance(turn_v, float):
            v = np.array([turn_v, run_v]).take(phase.view(np.int8))
        else:
            v = np.where(phase, run_v, turn_v)
        return v, np.where(phase, run_w, turn_w)


    def floats(self, n):
        """Its settings as float64 arrays of ``n`` robots, in :func:`_command`'s order."""
        return floats_of(self, self._SETTINGS, n)


_LOOPS = ("_command",)


def _command(new, u_rate, sign_coin, active_speed, heading_noise, passive_speed, turn_rate_min,
             turn_span):
    """:meth:`BatchMotion.command` of one robot (phase ``new``), in its order: ``(v, w)``."""
    if new:
        w = u_rate * 2.0
        w = w - 1.0
        return active_speed, w * heading_noise
    w = u_rate * turn_span
    w = w + turn_rate_min
    return passive_speed, w * (1.0 if sign_coin else -1.0)


def compile_loops():
    """Compile :func:`_command` (numba)."""
    from sim.batch_kernel.jit import jit_loops

    jit_loops(globals(), _LOOPS)


class PhaseForm:
    """Mixin of the batch forms that choose a phase and drive it with the learner's motion
    primitives (run-tumble, random-walk): the logging arrays, the previous reading, and
    :meth:`_drive`, which logs ``state = 2 f + r`` and ``action = (new != f)`` and returns
    the motion's command for the new phase."""

    _STATE = ("phase", "state", "action", "prev")

    def _phase_state(self, jobs, phase0):
        self.motion = BatchMotion(motions(jobs))
        self.phase = np.array(phase0, dtype=bool).reshape(-1)
        self.state = np.zeros(self.n, dtype=np.int8)
        self.action = np.zeros(self.n, dtype=np.int8)
        self.prev = np.zeros(self.n)
        self.reward = np.zeros(self.n)

    def _drive(self, f, r, new, x, words):
        self.state = f.view(np.int8) * np.int8(2) + r.view(np.int8)
        self.action = (new != f).view(np.int8)
        self.phase = new
        self.prev = np.asarray(x, dtype=np.float64)
        self.steps += 1
        return self.motion.command(new, words.u_rate(), words.sign_coin())

    def shrink(self, m):
        super().shrink(m)
        self.motion.shrink(m)
        self.reward = self.reward[:m]

    has_loop = True

    @classmethod
    def _loop_namespace(cls):
        """The globals of the form's module, which hold its ``_loop`` (compiled in place)."""
        return vars(sys.modules[cls.__module__])

    def _run_loop(self, reading, first, skipped, *own):
        """``decide_fast`` on the module's ``_loop``: the logging arrays written in place;
        ``own`` the form's arguments between ``steps`` and the motion's settings (its
        uniforms and settings, in the loop's order). Returns ``(v, w)``."""
        phase, state, action, prev = self._phase_arrays()
        v, w = np.empty(self.n), np.empty(self.n)
        self._loop_namespace()["_loop"](
            np.asarray(reading, dtype=np.float64), first, self._skipped(skipped), phase,
            state, action, prev, self.steps, *own, *self.motion.floats(self.n), v, w)
        return v, w

    @classmethod
    def compile_loop(cls):
        """Compile the motion's :func:`_command` and the form's ``_loop`` (numba)."""
        from sim.batch_kernel.jit import jit_loops

        compile_loops()
        jit_loops(cls._loop_namespace(), ("_loop",))

    def _phase_arrays(self):
        """The logging arrays as the loop writes them in place: phase as bool, state and
        action as int8 (owned arrays, made once)."""
        if not self.__dict__.get("_owned"):
            self.phase = np.array(self.phase, dtype=bool)
            self.state = np.array(self.state, dtype=np.int8)
            self.action = np.array(self.action, dtype=np.int8)
            self.prev = np.array(self.prev, dtype=np.float64)
            self._owned = True
        return self.phase, self.state, self.action, self.prev
