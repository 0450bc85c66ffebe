"""The minitaxis simulator: the core's control loop in a simulated world (pure Python).

A single run needs only the standard library (the batch engine, ``sim.batch``,
uses numpy). Modules, one job each:

================ =================================================================
module           what it holds
================ =================================================================
``kinematics``   Create 3 wheel conversions (thesis eq. 1-4), clipping, exact arcs
``fields``       light fields with one API: ``value(x, y, heading)`` (noiseless),
                 ``sample(x, y, heading, xi)``, ``peak``, ``describe()``
``profile``      measured profile -> natural cubic spline + Gaussian tail; CSV load
``zones``        the study's capture and crossing radii (thesis 5.1), where a run
                 ended (target, decoy)
``rooms``        rooms: the one description of a world (lamps that add, arena,
                 sensor model, listed or random starts, zones) from a TOML file
``sensor_model`` the room's sensor: ambient, additive and shot noise, the recorded
                 spread, quantum, saturation; its scalar port
``scenarios``    the four named scenarios, shipped room files, and their
                 ``--param`` settings
``world``        the physics (pose, walls, watchdog) and the port adapters: clock,
                 drive, sensor, pose, hazards, built together as ``SimPorts``
``stereo``       two sensors on the robot and their sensor model (``StereoModel``)
``metrics``      arrival, crossing, retention, closest approach, decoy arrival
                 (exact along arcs), action-0 share by heading-error bin, summaries
``intervals``    the Wilson interval of every count
``controllers``  a controller of the registry (:mod:`minitaxis.controllers`)
                 built on a run's seeded streams; its sensor model
``engine``       ``simulate``: the one place a run is assembled; a run =
                 ``Job`` -> result row; engines take a list of jobs
``compare``      controllers side by side, bootstrap medians, tables
``batch``,       the numpy batch engine: N robots per numpy step, the same fields,
``batch_*``      kinematics, metrics and learner arithmetic; its own per-robot
                 random streams (``get_engine("batch")``)
================ =================================================================

API in five lines::

    from sim.scenarios import scenario
    from sim.engine import Job, run

    scen = scenario("gaussian-orientation", noise=0.2)      # build a scenario
    scen.field.value(3.0, 3.5, 0.0)                         # noiseless reading there
    result = run(Job("gaussian-orientation", start_index=0, seed=7,
                     scenario_settings={"noise": 0.2}), scen)
    result["arrival_s"], result["retention"]                # None when never arrived

* **Rooms**: ``sim.rooms.load("my-room.toml", **settings)`` -> :class:`~sim.rooms.Room`
  (``docs/rooms.md``); a :class:`~sim.engine.Job` runs one with the scenario
  setting ``room``: ``Job(room.name, scenario_settings={"room": path})``.
* **Scenarios**: ``scenario(name, **settings)`` -> :class:`~sim.rooms.Room`
  with ``field``, ``peak``, ``starts`` ((x, y, heading_deg) tuples), the sensor
  model (``sensor_offset``, ``sensor_noise``, ``quantum``), ``arena`` and the
  metric radii; ``describe()`` is JSON for a report. Names: ``scenarios.NAMES``;
  settings: ``scenarios.SETTINGS``.
* **Evaluating a field**: ``scen.field.value(x, y, heading)`` is the reading of
  a sensor at ``(x, y)`` facing ``heading``, without noise. The robot's sensor
  sits ``scen.sensor_offset`` m ahead of its centre, so a robot at ``(x, y, h)``
  reads ``value(x + off cos h, y + off sin h, h)``
  (:meth:`sim.world.SimSensor.point`).
* **One run**: :func:`sim.engine.simulate` ``(scen, pose, controller, seed,
  duration_s, interval_s, recorders=(), sensor_model=None, *, start_index,
  watchdog_s, action_bins) -> result row`` is the one place a run is assembled:
  it builds the metrics observer, the :class:`~sim.world.World`, the ports
  (:func:`sim.engine.sim_ports`, a :class:`~sim.world.SimPorts`) and the
  recorders, and calls :func:`minitaxis.loop.run_loop` - the very loop a robot
  runs. :func:`sim.controllers.build` ``(name, seed, settings,
  motion_settings)`` makes any controller of the registry on the run's
  seeded streams (``minitaxis.seeding.stream(seed, "learner"|"motion")``; the
  world's noise is ``stream(seed, "world")``), and
  :func:`sim.controllers.sensor_model` the sensor model it needs (two sensors
  for Braitenberg 2b). :func:`sim.engine.run` does the same from a ``Job``.
* **Many runs**: :func:`sim.engine.run_jobs` (the ``"scalar"`` engine) takes a
  list of :class:`~sim.engine.Job` (scenario, start_index, seed, duration_s,
  interval_s, controller_settings/motion_settings/scenario_settings dicts, optional
  start/heading override, trace_path, action_bins, watchdog_s, controller);
  :func:`sim.engine.get_engine` resolves an engine by name. Every engine is
  ``engine(jobs, progress=None) -> [result]``, results in job order.
* **Randomness**: per run, ``stream(seed, "learner")`` (three uniforms per
  decision), ``stream(seed, "motion")`` (two per decision) and
  ``stream(seed, "world")``, from which :class:`sim.world.Normals` makes
  standard normals by Box-Muller in blocks of 256; per reading the sensor takes
  one for the field's own noise (when ``field.noisy``) and then one for the
  additive sensor noise (when ``sensor_noise > 0``).
* **Metrics**: :class:`sim.metrics.Metrics` is the world's observer: it gets
  every piece of motion (``add_motion``) and solves crossings in closed form.
  :func:`sim.metrics.from_trace` computes the same from trace rows;
  :func:`sim.metrics.summarize` summarises a list of results.
* **Trace rows**: ``run(job, scen, trace=open_file)`` writes the trace CSV
  (columns ``minitaxis.trace.COLUMNS``, one row per decision, written by the
  core's :class:`minitaxis.trace.CsvTrace`); ``run(job, scen, rows=[])`` fills
  the list with the same rows as tuples (:class:`sim.engine.RowRecorder`).
  Decision rows show the pose at the decision, the reading consumed and the
  learner's phase, state, action and reward; a row with a ``hazard`` (``bump``)
  and empty reading is a decision skipped because the robot had met a wall.
"""
