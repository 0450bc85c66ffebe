"""Baseline controllers for :func:`minitaxis.run_loop`, beside the learner.

Each is a controller like :class:`minitaxis.LearnerController`:
``act(reading)`` sets ``linear`` (m/s) and ``angular`` (rad/s) and the
logging attributes ``phase``, ``state``, ``action``, ``reward``; ``reset()``
starts it afresh; ``settings()`` returns its settings; ``to_dict()`` and
``from_dict(d, rng, motion)`` are its checkpoint state; ``build(rng, motion,
settings)`` is the factory the registry calls. Each module declares its own
settings as :class:`minitaxis.setting.Setting` records (``SETTINGS``) and its
search space (``SPACE``). Standard library only; not imported by
:mod:`minitaxis` itself.

=========================== ======================================================
module                      law
=========================== ======================================================
:mod:`.run_tumble`          run while the reading rises, tumble otherwise: the
                            learner's twin, at the learner's interval and motion
:mod:`.extremum`            Cochran and Krstic 2009, dither + washout; own interval
:mod:`.braitenberg`         vehicle 2b, crossed excitatory, two sensors
                            (``read_pair``); own interval
:mod:`.random_walk`         blind Markov switch over the learner's motion (the floor)
=========================== ======================================================

Which controllers exist, under which names, and how each is built, is said in
one place: :mod:`minitaxis.controllers`.
"""
