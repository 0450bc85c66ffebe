"""A run recorded as a ROS 2 bag: rosbag2 (format version 8) with MCAP storage, through ``rosbags``.

``minitaxis run --bag DIR`` writes ``DIR/metadata.yaml`` and ``DIR/DIR.mcap``
(what ``ros2 bag info``, Foxglove and ``rosbags`` open); ``minitaxis report
DIR --peak X,Y`` reads it back as it reads the run's CSV log
(:func:`trace_text`). Per decision, all at the same bag time:

=========================== ================================ =================================
topic                       type                             what
=========================== ================================ =================================
``<ns>/odom``               ``nav_msgs/msg/Odometry``        the odometry the decision's log
                                                             row used (one per decision; not
                                                             the robot's 20 Hz stream); only
                                                             with a pose source (the Create 3)
``/minitaxis/reading``      ``sensor_msgs/msg/Illuminance``  the reading the decision consumed
``<ns>/cmd_vel``            ``geometry_msgs/msg/Twist``      the command the drive was given
                                                             (zero while a hazard pauses the
                                                             run, and once more at the end:
                                                             the stop)
``/minitaxis/decision``     ``minitaxis_msgs/msg/Decision``  t, reading, phase, state, action,
                                                             reward, hazard: the log's row
``/diagnostics``            ``diagnostic_msgs/msg/           what the run published there,
                            DiagnosticArray``                1 Hz
=========================== ================================ =================================

The run's provenance (the log's ``#`` lines: controller, settings, seed,
version, sensor, drive; :mod:`minitaxis.provenance`) is the bag's
``custom_data`` entry ``minitaxis.provenance`` (in ``metadata.yaml``), and
:func:`trace_text` puts it back at the top of the log it rebuilds.

Why a type of our own for the decision: no standard message has these
fields; ``std_msgs/Float64MultiArray`` would lose their names and kinds. Its
definition (:data:`DECISION_MSG`) travels inside the MCAP file, so rosbags,
Foxglove and the ``mcap`` tools decode it with nothing installed; ``ros2 bag
play`` needs the type built in a ROS 2 workspace to publish that one topic.

**A crash leaves a readable bag.** rosbags' own MCAP writer keeps messages
in a 1 MiB chunk in memory and writes the index, the footer and
``metadata.yaml`` only on close: after SIGKILL the file has no footer, there is
no ``metadata.yaml``, and no reader opens it. Here (:class:`_CommittingMcap`)
``metadata.yaml`` is written when the bag opens and after every decision
(atomically: a temporary file renamed over it), and each decision's records
are written unchunked into the data section followed by a ``DataEnd`` record
and a footer with no summary, in one write, fsynced: after any decision the
file is a complete MCAP that readers scan from the start. The next decision
overwrites that tail. A clean close adds the summary (schemas, channels,
statistics) and the footer pointing at it. So a run killed at any moment
leaves a bag that holds every decision whose write had returned.
"""

import io
import math
import os
import threading
import time
from pathlib import Path

from minitaxis.errors import MinitaxisError
from hal.ros2 import messages

BAG_VERSION = 8  # rosbag2's metadata format of Jazzy
PROVENANCE_KEY = "minitaxis.provenance"  # custom_data: the log's comment lines
READING_TOPIC = "/minitaxis/reading"
DECISION_TOPIC = "/minitaxis/decision"
DECISION_MSGTYPE = "minitaxis_msgs/msg/Decision"
DECISION_MSG = """\
# One decision of a minitaxis run, or a pause for a hazard (then no decision was taken).
std_msgs/Header header
float64 t        # seconds since the run started: the log's t
float64 reading  # the reading the decision consumed (NaN while paused)
uint8 phase      # the phase chosen for the next interval: 0 passive (reorient), 1 active (run)
uint8 state      # 2 * (phase that produced the reading) + (1 if the reading improved): 0..3
uint8 action     # 0: no forced switch (the Markov switch may act); 1: forced switch
float64 reward   # the reward given at this decision (0 while paused)
string hazard    # empty, or the hazard that paused the run ("bump", "cliff", "wheel_drop")
"""
TWIST = "geometry_msgs/msg/Twist"
ODOMETRY = "nav_msgs/msg/Odometry"
ILLUMINANCE = "sensor_msgs/msg/Illuminance"
DIAGNOSTIC_ARRAY = "diagnostic_msgs/msg/DiagnosticArray"
_MAGIC = b"\x89MCAP0\r\n"


class BagError(MinitaxisError, ValueError):
    """A bag cannot be written there, or a directory is not a minitaxis run's bag."""


_TYPESTORE = []


def typestore():
    """rosbags' Jazzy type store with :data:`DECISION_MSG` registered (made once)."""
    if not _TYPESTORE:
        from rosbags.typesys import Stores, get_types_from_msg, get_typestore

        store = get_typestore(Stores.ROS2_JAZZY)
        store.register(get_types_from_msg(DECISION_MSG, DECISION_MSGTYPE))
        _TYPESTORE.append(store)
    return _TYPESTORE[0]


def _writer_classes():
    """``(writer class, storage class)``: rosbags' Writer and McapWriter, made crash-safe."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.rosbag2.storage_mcap import McapWriter, PendingChunk, write_record

    class _CommittingMcap(McapWriter):
        """rosbags' MCAP storage; after each :meth:`commit` the file is a complete MCAP."""

        def __init__(self, path, compression):
            super().__init__(path, compression)
            self.sync = True
            self.data_end = self.bio.tell()  # where the next records (and the tail) go

        def close_chunk(self):  # rosbags would start a 1 MiB chunk: records stay unchunked
            self.commit()

        def _pending(self):
            data = self.chunk.bio.getvalue()
            self.chunk = PendingChunk(2**63 - 1, 0, io.BytesIO(), {})
            self.chunk.msgs = _NoIndex()
            return data

        def commit(self):
            """Write the records so far, a DataEnd and a footer without summary: one write."""
            records = self._pending()
            tail = io.BytesIO()
            end = io.BytesIO()
            end.write((0).to_bytes(4, "little"))
            write_record(tail, 0x0F, end)  # DataEnd (no CRC)
            footer = io.BytesIO()
            footer.write(bytes(20))  # summary start 0, summary offset start 0, CRC 0
            write_record(tail, 0x02, footer)
            tail.write(_MAGIC)
            self.bio.seek(self.data_end)
            self.bio.write(records + tail.getvalue())
            self.bio.flush()
            if self.sync:
                os.fsync(self.bio.fileno())
            self.data_end += len(records)

        def close(self, version, metadata):
            records = self._pending()
            out = _Offset(self.data_end)
            file, self.bio = self.bio, out
            out.write(records)
            super().close(version, metadata)  # the summary and footer, at their true offsets
            file.seek(self.data_end)
            file.write(out.getvalue())
            file.truncate()
            file.flush()
            if self.sync:
                os.fsync(file.fileno())
            file.close()

        def abort(self):
            self.bio.close()

    class _CommittingWriter(Writer):
        STORAGE_PLUGINS = {StoragePlugin.MCAP: _CommittingMcap}

    return _CommittingWriter, _CommittingMcap, StoragePlugin


class _NoIndex(dict):
    """The chunk index rosbags keeps per message: not needed for unchunked records."""

    def __missing__(self, key):
        return []


class _Offset(io.BytesIO):
    """A buffer that reports positions from ``base`` (the summary's offsets are absolute)."""

    def __init__(self, base):
        super().__init__()
        self.base = base

    def tell(self):
        return self.base + super().tell()

    def close(self):  # rosbags closes its file at the end; the buffer is still read
        pass


def _stamp(ns):
    return divmod(int(ns), 1000000000)


class BagRecorder:
    """A run's bag at ``path`` (a directory that must not exist yet); see the module docstring.

    ``topics`` names ``cmd_vel`` and ``odom`` (the drive's; ``odom`` None without a pose
    source). Thread-safe: the run's thread records decisions, the diagnostics thread
    arrays. :meth:`close` finishes the bag; without it (a crash) the bag stays readable.
    """

    def __init__(self, path, cmd_vel: str = "/cmd_vel", odom: str | None = None,
                 diagnostics: bool = True, sync: bool = True, provenance: str = ""):
        self.path = Path(path)
        if os.path.lexists(self.path):
            raise BagError("bag %r exists: a bag is the run's own output and is never "
                           "overwritten; choose a new directory" % (str(path),))
        parent = self.path.parent
        if not parent.is_dir():
            raise BagError("bag %r: the folder %r does not exist" % (str(path), str(parent)))
        self.store = typestore()
        writer_cls, _, plugin = _writer_classes()
        self._writer = writer_cls(self.path, version=BAG_VERSION, storage_plugin=plugin.MCAP)
        self._lock = threading.Lock()
        self._wall0 = time.time_ns()
        self._mono0 = time.monotonic_ns()
        self._last_ns = 0
        self.decisions = 0
        self.closed = False
        try:
            self._writer.open()
        except Exception as e:  # rosbags' WriterError: the directory appeared meanwhile
            raise BagError("bag %r: %s" % (str(path), e)) from e
        self._writer.storage.sync = sync
        self._sync = sync
        if provenance:
            self._writer.set_custom_data(PROVENANCE_KEY, provenance)
        add = self._writer.add_connection
        self._conn = {"cmd_vel": add(cmd_vel, TWIST, typestore=self.store)}
        if odom is not None:
            self._conn["odom"] = add(odom, ODOMETRY, typestore=self.store)
        self._conn["reading"] = add(READING_TOPIC, ILLUMINANCE, typestore=self.store)
        self._conn["decision"] = add(DECISION_TOPIC, DECISION_MSGTYPE, typestore=self.store)
        if diagnostics:
            self._conn["diagnostics"] = add(messages.DIAGNOSTICS_TOPIC, DIAGNOSTIC_ARRAY,
                                            typestore=self.store)
        self._commit()  # proves the bag writable before anything moves

    # -- writing ------------------------------------------------------------------------------

    def _now_ns(self):
        ns = self._wall0 + time.monotonic_ns() - self._mono0
        self._last_ns = max(ns, self._last_ns)
        return self._last_ns

    def _write(self, name, msg, ns):
        data = self.store.serialize_cdr(msg, self._conn[name].msgtype)
        self._writer.write(self._conn[name], ns, data)

    def _commit(self):
        self._writer.storage.commit()
        _write_metadata(self._writer, self._sync)

    def _header(self, ns, frame_id=""):
        T = self.store.types
        sec, nanosec = _stamp(ns)
        return T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
            sec=sec, nanosec=nanosec), frame_id=frame_id)

    def _twist(self, linear, angular):
        T = self.store.types
        vec = T["geometry_msgs/msg/Vector3"]
        return T[TWIST](linear=vec(x=float(linear), y=0.0, z=0.0),
                        angular=vec(x=0.0, y=0.0, z=float(angular)))

    def _odometry(self, odom, ns):
        import numpy as np

        T = self.store.types
        qx, qy, qz, qw = messages.yaw_to_quaternion(odom.heading)
        header = self._header(ns if odom.stamp is None else int(round(odom.stamp * 1e9)),
                              messages.ODOM_FRAME)
        pose = T["geometry_msgs/msg/Pose"](
            position=T["geometry_msgs/msg/Point"](x=float(odom.x), y=float(odom.y), z=0.0),
            orientation=T["geometry_msgs/msg/Quaternion"](x=qx, y=qy, z=qz, w=qw))
        return T[ODOMETRY](
            header=header, child_frame_id=messages.BASE_FRAME,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=self._twist(odom.linear, odom.angular), covariance=np.zeros(36)))

    def decision(self, t, reading, controller, hazard, odom=None, command=(0.0, 0.0)):
        """One row of the log: ``odom`` a :class:`messages.Odom` (or None), ``command`` what
        the drive was told, ``(linear, angular)``; written and committed before it returns."""
        T = self.store.types
        with self._lock:
            ns = self._now_ns()
            if odom is not None and "odom" in self._conn:
                self._write("odom", self._odometry(odom, ns), ns)
            if reading is not None:
                self._write("reading", T[ILLUMINANCE](header=self._header(ns),
                                                      illuminance=float(reading), variance=0.0),
                            ns)
            self._write("cmd_vel", self._twist(*command), ns)
            paused = reading is None
            self._write("decision", T[DECISION_MSGTYPE](
                header=self._header(ns), t=float(t),
                reading=math.nan if paused else float(reading),
                phase=0 if paused else int(controller.phase),
                state=0 if paused else int(controller.state),
                action=0 if paused else int(controller.action),
                reward=0.0 if paused else float(controller.reward), hazard=hazard or ""), ns)
            self._commit()
            self.decisions += 1

    def stopped(self) -> None:
        """The drive was stopped on the way out: a zero ``cmd_vel``."""
        with self._lock:
            if not self.closed:
                ns = self._now_ns()
                self._write("cmd_vel", self._twist(0.0, 0.0), ns)
                self._commit()

    def diagnostics(self, array) -> None:
        """A :class:`messages.Diagnostics` published on ``/diagnostics``."""
        T = self.store.types
        with self._lock:
            if self.closed or "diagnostics" not in self._conn:
                return
            ns = self._now_ns()
            msg = T[DIAGNOSTIC_ARRAY](header=self._header(ns), status=[
                T["diagnostic_msgs/msg/DiagnosticStatus"](
                    level=int(st.level), name=st.name, message=st.message,
                    hardware_id=st.hardware_id,
                    values=[T["diagnostic_msgs/msg/KeyValue"](key=k, value=v)
                            for k, v in st.values])
                for st in array.statuses])
            self._write("diagnostics", msg, ns)
            self._commit()

    def close(self) -> None:
        """The summary, the footer and the final ``metadata.yaml``."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            self._writer.close()


def _write_metadata(writer, sync):
    """``metadata.yaml`` with the keys rosbags' Writer.close writes, for the messages so far
    (a temporary file renamed over the last one). Written as JSON, which is YAML too (in
    flow style), because dumping it with ruamel.yaml at every decision took 17 ms; the
    clean close leaves rosbags' own block-style file."""
    import json

    from rosbags.rosbag2.metadata import dump_qos_v8

    count = sum(writer.counts.values())
    start = writer.min_timestamp if count else 0
    duration = max(0, writer.max_timestamp - writer.min_timestamp) if count else 0
    name = writer.storage.path.name
    info = {
        "version": writer.version, "storage_identifier": "mcap", "relative_file_paths": [name],
        "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [{
            "topic_metadata": {"name": c.topic, "type": c.msgtype,
                               "serialization_format": c.ext.serialization_format,
                               "offered_qos_profiles": dump_qos_v8(c.ext.offered_qos_profiles),
                               "type_description_hash": c.digest},
            "message_count": writer.counts[c.id]} for c in writer.connections],
        "compression_format": "", "compression_mode": "",
        "files": [{"path": name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": writer.custom_data or None, "ros_distro": "rosbags",
    }
    tmp = writer.metapath.with_suffix(".yaml.tmp")
    with open(tmp, "w", encoding="utf-8") as f:
        f.write(json.dumps({"rosbag2_bagfile_information": info}, indent=1) + "\n")
        if sync:
            f.flush()
            os.fsync(f.fileno())
    os.replace(tmp, writer.metapath)


# -- reading -----------------------------------------------------------------------------------

def is_bag(path) -> bool:
    """Whether ``path`` is a rosbag2 directory (it holds a ``metadata.yaml``)."""
    return os.path.isdir(path) and os.path.isfile(os.path.join(path, "metadata.yaml"))


def read(path) -> list:
    """Every message of the bag at ``path``: ``(topic, msgtype, bag time ns, message)`` in bag
    order; BagError naming the bag when rosbags cannot read it."""
    from rosbags.rosbag2 import Reader

    store = typestore()
    out = []
    try:
        with Reader(path) as reader:
            for conn, ns, raw in reader.messages():
                out.append((conn.topic, conn.msgtype, ns,
                            store.deserialize_cdr(raw, conn.msgtype)))
    except (OSError, ValueError, KeyError, IndexError) as e:  # rosbags' ReaderError is one
        raise BagError("cannot read bag %r: %s" % (str(path), e)) from e
    except Exception as e:
        if type(e).__module__.startswith("rosbags"):
            raise BagError("cannot read bag %r: %s" % (str(path), e)) from e
        raise
    return out


class _Row:
    """A decision read back, with the attributes the trace writer takes from a controller."""

    def __init__(self, msg):
        self.phase, self.state, self.action = msg.phase, msg.state, msg.action
        self.reward = msg.reward


def decisions(path) -> list:
    """The decisions of the bag at ``path``, in order: dicts ``t``, ``reading`` (None while
    paused), ``phase``, ``state``, ``action``, ``reward``, ``hazard``, ``pose``
    ``(x, y, heading_rad)`` or None, ``command`` ``(linear, angular)`` or None, ``ns``."""
    by_ns = {}
    rows = []
    for topic, msgtype, ns, msg in read(path):
        seen = by_ns.setdefault(ns, {})
        if msgtype == ODOMETRY:
            q = msg.pose.pose.orientation
            seen["pose"] = (msg.pose.pose.position.x, msg.pose.pose.position.y,
                            messages.quaternion_to_yaw(q.x, q.y, q.z, q.w))
        elif msgtype == TWIST:
            seen["command"] = (msg.linear.x, msg.angular.z)
        elif msgtype == DECISION_MSGTYPE:
            paused = bool(msg.hazard)
            rows.append({"t": msg.t, "reading": None if paused else msg.reading,
                         "phase": None if paused else msg.phase,
                         "state": None if paused else msg.state,
                         "action": None if paused else msg.action,
                         "reward": None if paused else msg.reward,
                         "hazard": msg.hazard or None, "pose": seen.get("pose"),
                         "command": seen.get("command"), "ns": ns, "msg": msg})
    if not rows:
        raise BagError("bag %r holds no %s messages: it is not a minitaxis run's bag"
                       % (str(path), DECISION_MSGTYPE))
    return rows


def provenance(path) -> str:
    """The provenance the bag at ``path`` recorded (the log's ``#`` lines), or ``""``."""
    from rosbags.rosbag2 import Reader

    try:
        with Reader(path) as reader:
            # rosbags keeps the parsed metadata.yaml on the reader (0.9) or its storage (0.10+)
            meta = getattr(reader, "metadata", None) or getattr(reader.storage, "metadata", None)
            custom = getattr(meta, "custom", None) or {}
    except Exception as e:  # rosbags' ReaderError and what a damaged metadata.yaml raises
        raise BagError("cannot read bag %r: %s" % (str(path), e)) from e
    text = custom.get(PROVENANCE_KEY, "") if isinstance(custom, dict) else ""
    return text if isinstance(text, str) else ""


def trace_text(path) -> str:
    """The bag's decisions as the run's CSV log (:mod:`minitaxis.trace`), its provenance
    first, written by the same trace writer, so ``report`` reads a bag exactly as it
    reads a log."""
    from minitaxis.trace import CsvTrace

    out = io.StringIO()
    rows = decisions(path)
    comments = provenance(path)
    if not all(line.startswith("#") for line in comments.splitlines()):
        comments = ""  # not ours: the rows still read
    trace = CsvTrace(out, comments=comments)
    pose = _HeldPose()
    for row in rows:
        pose.value = row["pose"]
        trace.pose = pose if row["pose"] is not None else None
        if row["hazard"] is not None:
            trace(row["t"], None, None, row["hazard"])
        else:
            trace(row["t"], row["reading"], _Row(row["msg"]), None)
    return out.getvalue()


class _HeldPose:
    value = None

    def pose(self):
        return self.value
