"""The iRobot Create 3 over ROS 2, with or without a ROS 2 installation.

==================== ===========================================================
module               job
==================== ===========================================================
``names``            namespaces, topic names, DDS topic names, the domain id
``messages``         transport-neutral message values, hazard codes, stamps, the
                     ROS 2 type of each kind
``dds_types``        ROS 2 message types as Cyclone DDS structs, no ROS needed
``contract``         what a transport must do; QoS profiles; transport names
``transport``        the factory: ``open_transport``, what ``auto`` picks and why
``dds``              the ``dds`` transport (``cyclonedds`` package)
``rclpy_transport``  the ``rclpy`` transport (ROS 2's client)
``memory``           the ``memory`` transport: one process, no middleware (tests)
``create3``          the Create 3 as drive, pose and hazard source
``light``            light readings over ROS 2 (subscriber sensor, publisher)
``twin``             the simulator served as a Create-3-like endpoint
``session``          specs, options and the one transport a command shares
``probe``            the report of ``minitaxis probe --drive create3``
``plugin``           what ``minitaxis run`` / ``probe`` call
``diagnostics``      what ``run`` publishes on ``/diagnostics`` (levels, 1 Hz)
``bag``              ``run --bag``: the run as a rosbag2 (MCAP, ``rosbags``), crash-safe;
                     read back for ``report``
==================== ===========================================================

Imports go one way: ``contract`` and ``messages`` import no transport; the
transports import ``contract``; ``transport`` (the factory) imports them;
``session`` uses the factory; ``probe`` and ``plugin`` use ``session``.
Nothing here is imported by the core; the middleware packages are imported
only by the modules that need them.
"""
