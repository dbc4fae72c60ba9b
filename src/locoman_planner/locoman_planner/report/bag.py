"""A plan as a ROS 2 bag in MCAP, as `ros2 bag record` writes one (profile "ros2", CDR
messages, "ros2msg" schemas with their full definitions, QoS metadata on every channel), so
that `ros2 bag info`, `ros2 bag play` and Foxglove open it as it is.

Topics (bag time = ``start_time_ns`` + the plan's time):
  /robot_description  std_msgs/msg/String, the URDF, once at the start (latched), and the
                      new assembly's at each latch command that changes a modular robot's
  /tf_static          tf2_msgs/msg/TFMessage, once at the start (latched): the URDF's fixed
                      joints and every support's frame ``support/<id>`` in world
  /locoman/scene      visualization_msgs/msg/MarkerArray, at the start and at every latch
                      event (so a viewer that joins late sees it)
  /joint_states       sensor_msgs/msg/JointState at every trajectory point: positions (rad),
                      velocities (rad/s), efforts = the planned torques (N m)
  /tf                 tf2_msgs/msg/TFMessage: world -> grounded_si -> the URDF's root link
                      -> every link by its joint, world -> ``object/<id>``; every trajectory
                      point, or thinned to ``tf_rate``
  /locoman/latch_events  locoman_msgs/msg/LatchCommand at each latch command's time
The file carries rosbag2's own metadata record ("rosbag2": serialized_metadata, the
metadata.yaml that `ros2 bag record` writes, and ROS_DISTRO jazzy) and a Statistics record,
as a bag recorded on Jazzy does. write_bag_dir writes the bag as a rosbag2 directory: the
.mcap and its metadata.yaml beside it. A file appears whole or not at all (written beside
its path and renamed); the same timeline and options give the same bytes.
"""

from __future__ import annotations

import math
import os
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import yaml

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.robot import RobotDescription, as_assembly
from locoman_planner.report import bag_cdr, bag_schemas
from locoman_planner.report.bag_scene import scene_markers
from locoman_planner.report.bag_tf import Edge, TfTree, TreeError, build_tree

if TYPE_CHECKING:
    from locoman_planner.report.timeline import LatchEvent, Timeline

JOINT_STATE = "sensor_msgs/msg/JointState"
STRING = "std_msgs/msg/String"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"
LATCH_COMMAND = "locoman_msgs/msg/LatchCommand"
TF_MESSAGE = bag_schemas.TF_MESSAGE

# topic: (type, latched, QoS depth) as the usual publishers offer them
TOPICS = {
    "/robot_description": (STRING, True, 1),
    "/tf_static": (TF_MESSAGE, True, 1),
    "/locoman/scene": (MARKER_ARRAY, True, 1),
    "/joint_states": (JOINT_STATE, False, 10),
    "/tf": (TF_MESSAGE, False, 100),
    "/locoman/latch_events": (LATCH_COMMAND, True, 10),
}
_MAX_START_NS = (2 ** 31 - 1) * 10 ** 9  # builtin_interfaces/Time's sec is an int32
ROS_DISTRO = "jazzy"
METADATA_VERSION = 9  # rosbag2's metadata.yaml on Jazzy


@dataclass
class BagOptions:
    """How a plan becomes a bag.

    start_time_ns: bag time of the plan's t = 0, ns since the Unix epoch (0: the bag starts
        at 1970-01-01; give the time the plan is to run, or when it was made).
    tf_rate: /tf messages per second of plan time (Hz), 0 = one at every trajectory point;
        thinned /tf keeps the first and last points and every change of grounding.
    compression: MCAP chunk compression, "zstd" (rosbag2's default), "lz4" or "none".
    support_radius, support_thickness: the size of the support discs drawn (m).
    """
    start_time_ns: int = 0
    tf_rate: float = 0.0
    compression: str = "zstd"
    chunk_size: int = 1024 * 1024  # bytes
    support_radius: float = 0.065  # beyond the marks (data.MARK_RADIUS, 0.05 m)
    support_thickness: float = 0.004

    def __post_init__(self) -> None:
        if not isinstance(self.start_time_ns, int) or not 0 <= self.start_time_ns <= _MAX_START_NS:
            raise ValueError(f"start_time_ns must be an int of ns in 0..{_MAX_START_NS}")
        if not (math.isfinite(self.tf_rate) and self.tf_rate >= 0):
            raise ValueError("tf_rate must be >= 0 Hz (0: every trajectory point)")
        if self.compression not in ("zstd", "lz4", "none"):
            raise ValueError('compression must be "zstd", "lz4" or "none"')
        if self.chunk_size < 1024:
            raise ValueError("chunk_size must be at least 1024 bytes")
        if not (self.support_radius > 0 and self.support_thickness > 0):
            raise ValueError("support_radius and support_thickness must be > 0 m")


@dataclass(frozen=True)
class BagSummary:
    path: Path
    size_bytes: int
    message_counts: dict[str, int] = field(default_factory=dict)  # by topic
    start_ns: int = 0  # first and last message's bag time
    end_ns: int = 0
    write_seconds: float = 0.0  # wall time

    def __str__(self) -> str:
        total = sum(self.message_counts.values())
        return (f"{self.size_bytes / 1e6:.2f} MB, {total} messages on "
                f"{len(self.message_counts)} topics "
                f"({self.message_counts.get('/joint_states', 0)} joint states, "
                f"{self.message_counts.get('/locoman/latch_events', 0)} latch events), "
                f"{(self.end_ns - self.start_ns) / 1e9:.2f} s of plan, "
                f"written in {self.write_seconds:.1f} s")


def write_mcap(timeline: Timeline, path: Path | str, options: BagOptions | None = None
               ) -> Outcome[BagSummary]:
    """Write ``timeline`` (report.timeline.Timeline) as a ROS 2 bag to ``path`` (.mcap).
    INVALID_GOAL when the path cannot be written, INTERNAL_ERROR when a definition is
    missing or the frames are not one tree; no file is left behind on failure."""
    options = options or BagOptions()
    began = time.perf_counter()
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    if not directory.is_dir():
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"cannot write the bag {path}: there is no directory {directory} "
                               "(create it first)")
    if path.is_dir():
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"cannot write the bag {path}: it is a directory")
    try:
        rows = tf_rows(timeline, options.tf_rate)
        tree = build_tree(timeline, rows)
        schemas = {name: bag_schemas.full_text(name) for name, _, _ in TOPICS.values()}
    except (TreeError, bag_schemas.SchemaError) as error:
        return Outcome.failure(ErrorCode.INTERNAL_ERROR, f"cannot write the bag: {error}")
    try:
        descriptor, partial = tempfile.mkstemp(prefix=f".{path.name}.", dir=directory)
    except OSError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"cannot write the bag {path}: "
                                                       f"{error.strerror or error}")
    try:
        with os.fdopen(descriptor, "wb") as stream:
            counts, first, last = _write(stream, timeline, options, tree, rows, schemas,
                                         path.name)
            stream.flush()
            os.fsync(stream.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(partial, 0o666 & ~umask)  # as open() would have made it, not mkstemp's 0600
        os.replace(partial, path)
    except OSError as error:
        _remove(partial)
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"cannot write the bag {path}: "
                                                       f"{error.strerror or error}")
    except BaseException:
        _remove(partial)
        raise
    return Outcome.success(BagSummary(path, path.stat().st_size, counts, first, last,
                                      time.perf_counter() - began))


def _remove(partial: str) -> None:
    try:
        os.unlink(partial)
    except FileNotFoundError:
        pass


def tf_rows(timeline: Timeline, rate: float) -> np.ndarray:
    """The trajectory points that get a /tf message: all, or about ``rate`` per second of
    plan time plus the first, the last and each point where the grounding changes."""
    n = len(timeline.t)
    if rate <= 0 or n <= 2:
        return np.arange(n)
    keep, next_time = [], -math.inf
    for k, t in enumerate(timeline.t):
        switch = k > 0 and (timeline.states[k].grounded_end_effector
                            != timeline.states[k - 1].grounded_end_effector
                            or timeline.states[k].base_support
                            != timeline.states[k - 1].base_support)
        if t >= next_time - 1e-12 or switch or k == n - 1:
            keep.append(k)
            next_time = t + 1.0 / rate
    return np.array(keep)


def bag_time(options: BagOptions, seconds: float) -> int:
    """Bag time in ns of a plan time in s."""
    return options.start_time_ns + int(round(seconds * 1e9))


def stamp(ns: int) -> dict:
    return {"sec": ns // 10 ** 9, "nanosec": ns % 10 ** 9}


def _transforms(edges: list[Edge], header_stamp: dict) -> list[dict]:
    """The fixed ``edges`` as TransformStamped data."""
    result = []
    for edge in edges:
        x, y, z, qx, qy, qz, qw = edge.poses.tolist()
        result.append({"header": {"stamp": header_stamp, "frame_id": edge.parent},
                       "child_frame_id": edge.child,
                       "transform": {"translation": {"x": x, "y": y, "z": z},
                                     "rotation": {"x": qx, "y": qy, "z": qz, "w": qw}}})
    return result


def _write(stream, timeline: Timeline, options: BagOptions, tree: TfTree, rows: np.ndarray,
           schemas: dict[str, str], file_name: str) -> tuple[dict[str, int], int, int]:
    # Imported here: mcap's writer (its compressors) takes a quarter of a second to load,
    # and only `locoman export` needs it.
    from mcap.well_known import MessageEncoding, SchemaEncoding
    from mcap.writer import CompressionType, Writer
    from mcap_ros2 import __version__ as ros2_version

    # mcap_ros2's own Writer registers channels without metadata, and rosbag2 needs the
    # QoS on each: so its schema-driven encoder is used directly (the package is pinned).
    from mcap_ros2._dynamic import serialize_dynamic

    compression = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                   "none": CompressionType.NONE}[options.compression]
    writer = Writer(stream, chunk_size=options.chunk_size, compression=compression,
                    enable_data_crcs=True)  # as rosbag2's writer: a CRC for the data section too
    writer.start(profile="ros2", library=f"locoman mcap-ros2-support/{ros2_version}")
    encoders, schema_ids, channels = {}, {}, {}
    for topic, (type_name, latched, depth) in TOPICS.items():
        if type_name not in schema_ids:
            schema_ids[type_name] = writer.register_schema(
                type_name, SchemaEncoding.ROS2, schemas[type_name].encode())
            encoders[type_name] = serialize_dynamic(type_name, schemas[type_name])[type_name]
        channels[topic] = writer.register_channel(
            topic, MessageEncoding.CDR, schema_ids[type_name],
            {"offered_qos_profiles": bag_schemas.offered_qos(depth, latched),
             "topic_type_hash": bag_schemas.type_hash(type_name)})
    counts = {topic: 0 for topic in TOPICS}

    def put(topic: str, ns: int, message: dict | bytes) -> None:
        data = message if isinstance(message, bytes) else encoders[TOPICS[topic][0]](message)
        writer.add_message(channels[topic], log_time=ns, data=data, publish_time=ns,
                           sequence=counts[topic])
        counts[topic] += 1

    start = options.start_time_ns
    put("/robot_description", start, {"data": timeline.urdf_text})
    descriptions = _descriptions(timeline, options)
    put("/tf_static", start, {"transforms": _transforms(tree.static, stamp(start))})
    markers = [(start, scene_markers(timeline.scene, stamp(start), options.support_radius,
                                     options.support_thickness))]
    events = [(bag_time(options, e.time), e) for e in timeline.latch_events]
    for ns, _ in events:
        markers.append((ns, scene_markers(timeline.scene, stamp(ns), options.support_radius,
                                          options.support_thickness)))
    tf_at = {int(k): i for i, k in enumerate(rows)}
    names = [name.encode() for name in timeline.joint_names]
    tf = bag_cdr.TfEncoder([(e.parent.encode(), e.child.encode()) for e in tree.dynamic])
    tf_poses = np.stack([e.poses for e in tree.dynamic], axis=1)  # (rows, edges, 7)
    marker_next, event_next, description_next = 0, 0, 0
    for k, t in enumerate(timeline.t):
        ns = bag_time(options, float(t))
        # what happens at or before this point goes first, in time order
        while description_next < len(descriptions) and descriptions[description_next][0] <= ns:
            put("/robot_description", *descriptions[description_next])
            description_next += 1
        while marker_next < len(markers) and markers[marker_next][0] <= ns:
            put("/locoman/scene", *markers[marker_next])
            marker_next += 1
        while event_next < len(events) and events[event_next][0] <= ns:
            put("/locoman/latch_events", events[event_next][0],
                _latch_message(events[event_next][1]))
            event_next += 1
        put("/joint_states", ns, bag_cdr.joint_state(ns, names, timeline.q[k], timeline.v[k],
                                                     timeline.tau[k]))
        if k in tf_at:
            put("/tf", ns, tf.encode(ns, tf_poses[tf_at[k]]))
    for ns, message in descriptions[description_next:]:  # events after the last point
        put("/robot_description", ns, message)
    for ns, message in markers[marker_next:]:
        put("/locoman/scene", ns, message)
    for ns, event in events[event_next:]:
        put("/locoman/latch_events", ns, _latch_message(event))
    last = max([bag_time(options, float(timeline.t[-1]))] + [ns for ns, _ in events])
    information = rosbag2_metadata(file_name, counts, start, last)
    writer.add_metadata("rosbag2", {"serialized_metadata": yaml.safe_dump(
        information["rosbag2_bagfile_information"], sort_keys=False), "ROS_DISTRO": ROS_DISTRO})
    writer.finish()  # with its Statistics record (message counts per channel, times)
    return counts, start, last


def _descriptions(timeline, options: BagOptions) -> list[tuple[int, dict]]:
    """A reconfiguration's /robot_description messages: the URDF of each assembly it makes,
    at the bag time it makes it."""
    config = timeline.scene.robot.config
    return [(bag_time(options, time_s), {"data": RobotDescription(
        as_assembly(config, config.modular.assemblies[name])).urdf_text})
        for time_s, name in timeline.assembly_changes() if name]


def rosbag2_metadata(file_name: str, counts: dict[str, int], first: int, last: int) -> dict:
    """rosbag2's metadata.yaml (version 9, Jazzy) of a bag of one file ``file_name`` with
    ``counts`` messages per topic (of TOPICS) from bag time ``first`` to ``last`` (ns)."""
    total, span = sum(counts.values()), last - first
    topics = [{"topic_metadata": {
        "name": topic, "type": type_name, "serialization_format": "cdr",
        "offered_qos_profiles": yaml.safe_load(bag_schemas.offered_qos(depth, latched)),
        "type_description_hash": bag_schemas.type_hash(type_name)},
        "message_count": counts[topic]} for topic, (type_name, latched, depth) in TOPICS.items()]
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION, "storage_identifier": "mcap",
        "duration": {"nanoseconds": span}, "starting_time": {"nanoseconds_since_epoch": first},
        "message_count": total, "topics_with_message_count": topics,
        "compression_format": "", "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": first},
                   "duration": {"nanoseconds": span}, "message_count": total}],
        "custom_data": {}, "ros_distro": ROS_DISTRO}}


def write_bag_dir(timeline: Timeline, directory: Path | str, options: BagOptions | None = None
                  ) -> Outcome[BagSummary]:
    """Write ``timeline`` as a rosbag2 bag directory, as `ros2 bag record -s mcap` leaves
    one: ``directory``/<its name>_0.mcap and metadata.yaml (created if missing; an existing
    bag in it is replaced)."""
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"cannot make the bag directory "
                                                       f"{directory}: {error.strerror or error}")
    name = f"{directory.resolve().name or 'bag'}_0.mcap"
    written = write_mcap(timeline, directory / name, options)
    if not written.ok:
        return written
    summary = written.value
    information = rosbag2_metadata(name, summary.message_counts, summary.start_ns,
                                   summary.end_ns)
    try:
        _replace_text(directory / "metadata.yaml", yaml.safe_dump(information, sort_keys=False))
    except OSError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"cannot write {directory}/metadata.yaml"
                                                       f": {error.strerror or error}")
    return written


def _replace_text(path: Path, text: str) -> None:
    partial = path.with_name(f".{path.name}.partial")
    partial.write_text(text)
    os.replace(partial, path)


def _latch_message(event: LatchEvent) -> dict:
    whole = int(round(event.time * 1e9))
    return {"time_from_start": stamp(whole), "interface_a": event.interface_a,
            "interface_b": event.interface_b, "rotation_index": event.rotation_index,
            "latch": event.latch}
