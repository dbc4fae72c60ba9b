"""A plan as a ROS 2 bag in MCAP: written from a real plan (the paper's D3, planned here
offline), read back with the mcap reader and the ROS 2 decoder, and checked against the
plan file's data, the Timeline, and ROS 2's own serialization."""

from __future__ import annotations

import os

import numpy as np
import pinocchio as pin
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from locoman_common.errors import ErrorCode
from locoman_common.state import ContactState
from locoman_planner.contact.progress import Progress
from locoman_planner.contact.task_planner import TaskGoal, TaskOptions, TaskPlanner
from locoman_planner.report import bag_schemas
from locoman_planner.report.bag import BagOptions, write_mcap
from locoman_planner.report.timeline import Timeline

START_NS = 1_765_000_000_123_456_789  # an arbitrary bag time for the plan's t = 0
TOPICS = {
    "/joint_states": "sensor_msgs/msg/JointState",
    "/tf": "tf2_msgs/msg/TFMessage",
    "/tf_static": "tf2_msgs/msg/TFMessage",
    "/robot_description": "std_msgs/msg/String",
    "/locoman/latch_events": "locoman_msgs/msg/LatchCommand",
    "/locoman/scene": "visualization_msgs/msg/MarkerArray",
}


def _ns(duration: dict) -> int:
    return duration["sec"] * 10 ** 9 + duration["nanosec"]


class Bag:
    """A bag read back: its summary and every message in file order, decoded."""

    def __init__(self, path):
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
            self.header = reader.get_header()
            self.summary = reader.get_summary()
            self.messages = [(channel.topic, message, decoded) for _, channel, message, decoded
                             in reader.iter_decoded_messages(log_time_order=False)]

    def on(self, topic):
        return [(m, d) for t, m, d in self.messages if t == topic]


@pytest.fixture(scope="module")
def written(d3, tmp_path_factory):
    path = tmp_path_factory.mktemp("bag") / "D3.mcap"
    outcome = write_mcap(d3[1], path, BagOptions(start_time_ns=START_NS))
    assert outcome.ok, outcome.message
    return outcome.value, Bag(path)


def test_topics_schemas_and_profile_are_rosbag2s(written):
    summary, bag = written
    assert bag.header.profile == "ros2"
    channels = {c.topic: c for c in bag.summary.channels.values()}
    assert set(channels) == set(TOPICS)
    for topic, channel in channels.items():
        schema = bag.summary.schemas[channel.schema_id]
        assert (schema.name, schema.encoding, channel.message_encoding) == (
            TOPICS[topic], "ros2msg", "cdr")
        (qos,) = yaml.safe_load(channel.metadata["offered_qos_profiles"])
        # latched as their publishers are: a viewer joining late still gets them
        latched = topic not in ("/joint_states", "/tf")
        assert qos["durability"] == ("transient_local" if latched else "volatile"), topic
        assert qos["reliability"] == "reliable" and qos["history"] == "keep_last"
        assert qos["depth"] >= 1 and qos["deadline"] == {"sec": 9223372036, "nsec": 854775807}
        assert channel.metadata["topic_type_hash"].startswith("RIHS01_")
    # read once more as a stream, the whole file with every CRC checked, as a player does
    from mcap.reader import NonSeekingReader

    with open(summary.path, "rb") as f:
        streamed = sum(1 for _ in NonSeekingReader(f, validate_crcs=True).iter_messages())
    assert streamed == len(bag.messages) == bag.summary.statistics.message_count
    assert summary.message_counts == {c.topic: bag.summary.statistics.channel_message_counts[i]
                                      for i, c in bag.summary.channels.items()}


def test_schemas_are_the_installed_definitions_with_their_dependencies(written):
    """Each schema is its .msg file, then each dependency once after a separator line and a
    `MSG: pkg/Type` line, as `ros2 bag record` writes it."""
    _, bag = written
    from ament_index_python.packages import get_package_share_directory

    for schema in bag.summary.schemas.values():
        text = schema.data.decode()
        blocks = text.split("\n" + "=" * 80 + "\n")
        package, _, name = schema.name.split("/")
        if schema.name != "tf2_msgs/msg/TFMessage":
            with open(os.path.join(get_package_share_directory(package), "msg",
                                   f"{name}.msg")) as f:
                assert blocks[0] == f.read()
        names = []
        for block in blocks[1:]:
            first, _, body = block.partition("\n")
            assert first.startswith("MSG: ")
            dep_package, dep_name = first[5:].split("/")
            with open(os.path.join(get_package_share_directory(dep_package), "msg",
                                   f"{dep_name}.msg")) as f:
                assert body == f.read()
            names.append(first[5:])
        assert len(names) == len(set(names))
    tf = next(s for s in bag.summary.schemas.values() if s.name == "tf2_msgs/msg/TFMessage")
    assert tf.data.decode().startswith("geometry_msgs/TransformStamped[] transforms\n")
    assert "MSG: geometry_msgs/TransformStamped\n" in tf.data.decode()


def test_ros2_reads_the_messages_with_its_own_types(written, d3):
    """rclpy's typesupport deserializes the bag's CDR into the installed message classes,
    with the plan's values and the same size as its own serialization: the schemas are
    the types ROS 2 publishes."""
    from locoman_msgs.msg import LatchCommand
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    from std_msgs.msg import String
    from visualization_msgs.msg import MarkerArray

    data, timeline = d3
    _, bag = written
    k = len(timeline.t) // 2
    message, _ = bag.on("/joint_states")[k]
    state = deserialize_message(message.data, JointState)
    point = data["trajectory"]["points"][k]
    assert state.header.stamp.sec * 10 ** 9 + state.header.stamp.nanosec == \
        START_NS + _ns(point["time_from_start"])
    order = [list(state.name).index(n) for n in data["trajectory"]["joint_names"]]
    assert [state.position[i] for i in order] == point["positions"]
    assert [state.velocity[i] for i in order] == point["velocities"]
    assert list(state.effort) == timeline.tau[k].tolist()
    assert len(serialize_message(state)) == len(message.data)
    message, _ = bag.on("/robot_description")[0]
    assert deserialize_message(message.data, String).data == timeline.urdf_text
    for (message, _), command in zip(bag.on("/locoman/latch_events"), data["latch_commands"]):
        event = deserialize_message(message.data, LatchCommand)
        assert (event.time_from_start.sec, event.time_from_start.nanosec,
                event.interface_a, event.interface_b, event.rotation_index, event.latch) == (
            command["time_from_start"]["sec"], command["time_from_start"]["nanosec"],
            command["interface_a"], command["interface_b"], command["rotation_index"],
            command["latch"])
        assert len(serialize_message(event)) == len(message.data)
    message, decoded = bag.on("/locoman/scene")[0]
    markers = deserialize_message(message.data, MarkerArray).markers
    assert [(m.ns, m.id, m.type, m.header.frame_id, m.text) for m in markers] == [
        (m.ns, m.id, m.type, m.header.frame_id, m.text) for m in decoded.markers]
    assert len(serialize_message(MarkerArray(markers=markers))) == len(message.data)


def test_counts_and_time_range(written, d3):
    data, timeline = d3
    summary, bag = written
    points = data["trajectory"]["points"]
    counts = summary.message_counts
    assert counts["/joint_states"] == counts["/tf"] == len(points) > 1000
    assert counts["/locoman/latch_events"] == len(data["latch_commands"]) >= 4
    assert counts["/locoman/scene"] == 1 + len(data["latch_commands"])
    end = START_NS + _ns(points[-1]["time_from_start"])
    stats = bag.summary.statistics
    assert (stats.message_start_time, stats.message_end_time) == (START_NS, end)
    assert (summary.start_ns, summary.end_ns) == (START_NS, end)
    stamps = [m.log_time for m, _ in bag.on("/joint_states")]
    assert stamps[0] == START_NS and stamps[-1] == end
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    log_times = [m.log_time for _, m, _ in bag.messages]
    assert log_times == sorted(log_times)  # written in time order, as a recorder does


def test_every_joint_state_is_the_plans_trajectory_point(written, d3):
    data, timeline = d3
    _, bag = written
    trajectory = data["trajectory"]
    names = trajectory["joint_names"]
    states = bag.on("/joint_states")
    assert len(states) == len(trajectory["points"])
    for k, ((message, state), point) in enumerate(zip(states, trajectory["points"])):
        ns = START_NS + _ns(point["time_from_start"])
        assert message.log_time == message.publish_time == ns
        assert state.header.stamp.sec * 10 ** 9 + state.header.stamp.nanosec == ns
        order = [state.name.index(n) for n in names]
        assert len(state.name) == len(names)
        assert [state.position[i] for i in order] == point["positions"]
        assert [state.velocity[i] for i in order] == point["velocities"]
        assert list(state.effort) == timeline.tau[k].tolist()


def _matrix(transform) -> np.ndarray:
    r, t = transform.rotation, transform.translation
    h = np.eye(4)
    h[:3, :3] = pin.Quaternion(r.w, r.x, r.y, r.z).normalized().toRotationMatrix()
    h[:3, 3] = [t.x, t.y, t.z]
    return h


def _parents(bag):
    static = {t.child_frame_id: (t.header.frame_id, _matrix(t.transform))
              for _, d in bag.on("/tf_static") for t in d.transforms}
    return static, [(m, {t.child_frame_id: (t.header.frame_id, _matrix(t.transform))
                         for t in d.transforms}, d) for m, d in bag.on("/tf")]


def test_tf_is_one_tree_at_every_time(written, d3):
    """Every frame has one parent (the same one all along) and reaches world."""
    _, bag = written
    static, dynamic = _parents(bag)
    parent_of = {child: parent for child, (parent, _) in static.items()}
    for _, frames, decoded in dynamic:
        assert len(frames) == len(decoded.transforms)  # no child twice in a message
        for child, (parent, _) in frames.items():
            assert child not in static
            assert parent_of.setdefault(child, parent) == parent
    for frame in parent_of:
        seen = set()
        while frame != "world":
            assert frame not in seen
            seen.add(frame)
            frame = parent_of[frame]
    timeline = d3[1]
    assert set(timeline.link_names) | {f"object/{o}" for o in timeline.object_ids} \
        | {f"support/{s}" for s in timeline.scene.supports} | {"grounded_si"} == set(parent_of)


def _check_chained_poses(bag, timeline, samples):
    """Chaining /tf and /tf_static from world to each link and object at the /tf messages
    ``samples`` gives the Timeline's world poses, to 1e-9 m and 1e-9 (rotation matrices)."""
    static, dynamic = _parents(bag)
    for k in samples:
        message, frames, _ = dynamic[k]
        assert message.log_time == START_NS + int(round(timeline.t[k] * 1e9))
        frames = {**frames, **static}

        def world(frame):
            h = np.eye(4)
            while frame != "world":
                parent, local = frames[frame]
                h = local @ h
                frame = parent
            return h

        for i, link in enumerate(timeline.link_names):
            expected = timeline.link_poses[k, i]
            h = world(link)
            assert np.abs(h[:3, 3] - expected[:3]).max() < 1e-9, (k, link)
            rotation = pin.Quaternion(expected[6], *expected[3:6]).toRotationMatrix()
            assert np.abs(h[:3, :3] - rotation).max() < 1e-9, (k, link)
        for i, object_id in enumerate(timeline.object_ids):
            h = world(f"object/{object_id}")
            assert np.abs(h[:3, 3] - timeline.object_poses[k, i, :3]).max() < 1e-9


def test_chaining_tf_from_world_puts_every_link_where_the_timeline_says(written, d3):
    _, timeline = d3
    _, bag = written
    grounded = [s.grounded_end_effector for s in timeline.states]
    switches = [k for k in range(1, len(grounded)) if grounded[k] != grounded[k - 1]]
    held = [k for k, s in enumerate(timeline.states) if s.grasp is not None]
    assert switches and held  # D3 walks, then carries module_4
    samples = sorted(set(range(0, len(timeline.t), 40)) | {len(timeline.t) - 1}
                     | {held[len(held) // 2]} | {k + d for k in switches for d in (-1, 0, 1)})
    _check_chained_poses(bag, timeline, samples)


def test_the_multi_arm_robots_bag_is_one_tree_too(mar_scene, tmp_path):
    """MIRROR's MAR (two arms and a torso, its URDF rooted at the torso) walking one step
    (the task L6): the tree and the chained poses, as for the WM."""
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data

    goal = TaskGoal(1, ContactState.initial(mar_scene), target_support="backplane/pp1m1",
                    seed=1)
    result = TaskPlanner(mar_scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    timeline = Timeline.build(mar_scene, to_data(plan_msg(mar_scene, result.value.plan)))
    assert timeline.ok, timeline.message
    timeline = timeline.value
    outcome = write_mcap(timeline, tmp_path / "L6.mcap", BagOptions(start_time_ns=START_NS))
    assert outcome.ok, outcome.message
    bag = Bag(tmp_path / "L6.mcap")
    static, dynamic = _parents(bag)
    parent_of = {child: parent for child, (parent, _) in static.items()}
    for _, frames, _ in dynamic:
        for child, (parent, _) in frames.items():
            assert parent_of.setdefault(child, parent) == parent
    assert parent_of["grounded_si"] == "world"
    tree = timeline.scene.robot.tree
    (root,) = set(tree.links) - {j.child for j in tree.joints}
    assert root == "torso" and parent_of[root] == "grounded_si"
    _check_chained_poses(bag, timeline, range(0, len(timeline.t), 25))


def test_static_parts_and_the_urdf_come_first_and_once(written, d3):
    _, timeline = d3
    _, bag = written
    topics = [t for t, _, _ in bag.messages]
    assert topics.count("/tf_static") == topics.count("/robot_description") == 1
    assert set(topics[:2]) == {"/tf_static", "/robot_description"}
    (message, description), = bag.on("/robot_description")
    assert description.data == timeline.urdf_text and message.log_time == START_NS
    (message, tf_static), = bag.on("/tf_static")
    assert message.log_time == START_NS
    supports = {t.child_frame_id: t for t in tf_static.transforms if t.header.frame_id == "world"}
    for support in timeline.scene.supports.values():
        h = _matrix(supports[f"support/{support.id}"].transform)
        assert np.abs(h - support.pose.homogeneous).max() < 1e-12


def test_latch_events_and_the_scene_markers(written, d3, wm_scene):
    data, _ = d3
    _, bag = written
    events = bag.on("/locoman/latch_events")
    for (message, event), command in zip(events, data["latch_commands"]):
        assert message.log_time == START_NS + _ns(command["time_from_start"])
        assert (event.interface_a, event.interface_b, event.rotation_index, event.latch) == (
            command["interface_a"], command["interface_b"], command["rotation_index"],
            command["latch"])
    scenes = bag.on("/locoman/scene")
    assert [m.log_time for m, _ in scenes] == [START_NS] + [m.log_time for m, _ in events]
    markers = scenes[0][1].markers
    by_ns = {}
    for marker in markers:
        by_ns.setdefault(marker.ns, []).append(marker)
    assert len(by_ns["bodies"]) == len(wm_scene.bodies)
    assert len(by_ns["supports"]) == len(by_ns["support_labels"]) == len(wm_scene.supports)
    assert len(by_ns["rotation_marks"]) == 4 * len(wm_scene.supports)
    assert {m.text for m in by_ns["support_labels"]} == set(wm_scene.supports)
    objects = by_ns["objects"]
    assert {m.header.frame_id for m in objects} == {f"object/{o}" for o in wm_scene.objects}
    assert all(m.frame_locked for m in objects)
    assert len({(m.ns, m.id) for m in markers}) == len(markers)  # ids unique per namespace
    # the marks sit on the support's face around its centre, mark 1 on its x axis
    support = next(iter(wm_scene.supports.values()))
    mark = by_ns["rotation_marks"][0].pose.position
    local = support.pose.actInv(np.array([mark.x, mark.y, mark.z]))
    assert local[0] > 0 and abs(local[1]) < 1e-12 and abs(local[2]) < 1e-12


def test_the_same_plan_gives_the_same_bytes_and_tf_can_be_thinned(d3, tmp_path):
    _, timeline = d3
    # The same name in two places (the file's name is in its rosbag2 metadata).
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    a, b = tmp_path / "a" / "plan.mcap", tmp_path / "b" / "plan.mcap"
    assert write_mcap(timeline, a, BagOptions(start_time_ns=5)).ok
    assert write_mcap(timeline, b, BagOptions(start_time_ns=5)).ok
    assert a.read_bytes() == b.read_bytes()
    thin = write_mcap(timeline, tmp_path / "thin.mcap", BagOptions(tf_rate=10.0))
    assert thin.ok, thin.message
    count = thin.value.message_counts["/tf"]
    stamps = [m.log_time for m, _ in Bag(tmp_path / "thin.mcap").on("/tf")]
    assert stamps[0] == 0 and stamps[-1] == int(round(timeline.duration * 1e9))
    assert timeline.duration * 10 <= count <= timeline.duration * 10 + 20
    assert np.diff(stamps).min() > 0


def test_a_path_that_cannot_be_written_fails_clearly_and_leaves_no_file(d3, tmp_path):
    _, timeline = d3
    missing = tmp_path / "no_such_dir" / "plan.mcap"
    outcome = write_mcap(timeline, missing)
    assert not outcome.ok and outcome.code == ErrorCode.INVALID_GOAL
    assert str(missing.parent) in outcome.message and "no directory" in outcome.message
    assert not missing.parent.exists()
    outcome = write_mcap(timeline, tmp_path)
    assert not outcome.ok and "directory" in outcome.message
    read_only = tmp_path / "ro"
    read_only.mkdir()
    read_only.chmod(0o500)
    try:
        outcome = write_mcap(timeline, read_only / "plan.mcap")
        if os.geteuid() != 0:  # root writes anywhere
            assert not outcome.ok and "cannot write the bag" in outcome.message
            assert list(read_only.iterdir()) == []
    finally:
        read_only.chmod(0o700)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ro"]


def test_options_are_validated():
    for bad in ({"start_time_ns": -1}, {"start_time_ns": 1.5}, {"tf_rate": -1.0},
                {"tf_rate": float("nan")}, {"compression": "gzip"}, {"support_radius": 0.0}):
        with pytest.raises(ValueError):
            BagOptions(**bad)


def test_tf_messages_hash_is_computed_as_rosidl_does():
    """TFMessage has no installed description here: its hash is built from its field's
    type, the way that reproduces an installed message of the same shape exactly."""
    made = bag_schemas.sequence_of("visualization_msgs/msg/MarkerArray",
                                   "visualization_msgs/msg/Marker", "markers")
    assert bag_schemas.rihs01(made) == bag_schemas.type_hash(
        "visualization_msgs/msg/MarkerArray")
    assert bag_schemas.type_hash("tf2_msgs/msg/TFMessage").startswith("RIHS01_")


def test_the_fast_encoders_write_what_the_generic_one_writes(d3):
    """/joint_states and /tf are encoded by report.bag_cdr; mcap_ros2's encoder, driven by
    the schema text, writes the same bytes."""
    from mcap_ros2._dynamic import serialize_dynamic

    from locoman_planner.report import bag_cdr
    from locoman_planner.report.bag_tf import build_tree

    _, timeline = d3
    def encoder(name):
        return serialize_dynamic(name, bag_schemas.full_text(name))[name]

    joint_state = encoder("sensor_msgs/msg/JointState")
    tf = encoder("tf2_msgs/msg/TFMessage")
    rows = np.array([0, len(timeline.t) // 3, len(timeline.t) - 1])
    tree = build_tree(timeline, rows)
    encoder_of_tf = bag_cdr.TfEncoder([(e.parent.encode(), e.child.encode())
                                       for e in tree.dynamic])
    for i, k in enumerate(rows):
        ns = START_NS + 10 ** 9 * i + 7
        stamp = {"sec": ns // 10 ** 9, "nanosec": ns % 10 ** 9}
        expected = joint_state({"header": {"stamp": stamp, "frame_id": ""},
                                "name": timeline.joint_names, "position": timeline.q[k].tolist(),
                                "velocity": timeline.v[k].tolist(),
                                "effort": timeline.tau[k].tolist()})
        assert bag_cdr.joint_state(ns, [n.encode() for n in timeline.joint_names],
                                   timeline.q[k], timeline.v[k], timeline.tau[k]) == expected
        transforms = [{"header": {"stamp": stamp, "frame_id": e.parent},
                       "child_frame_id": e.child,
                       "transform": {"translation": dict(zip("xyz", e.poses[i, :3].tolist())),
                                     "rotation": dict(zip("xyzw", e.poses[i, 3:].tolist()))}}
                      for e in tree.dynamic]
        assert encoder_of_tf.encode(ns, np.stack([e.poses[i] for e in tree.dynamic])) == tf(
            {"transforms": transforms})


def test_check_tree_refuses_two_parents_cycles_and_loose_frames():
    from locoman_planner.report.bag_tf import TreeError, check_tree

    check_tree("world", [("world", "a"), ("a", "b"), ("world", "c")])
    for edges, words in (([("world", "a"), ("b", "a")], "two parents"),
                         ([("world", "a"), ("b", "c"), ("c", "b")], "cycle"),
                         ([("world", "a"), ("x", "b")], "does not hang from world"),
                         ([("a", "world")], "root frame")):
        with pytest.raises(TreeError, match=words):
            check_tree("world", edges)


@pytest.mark.parametrize("type_name, jazzy", [
    ("tf2_msgs/msg/TFMessage",
     "RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087"),
    ("sensor_msgs/msg/JointState",
     "RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e"),
    ("trajectory_msgs/msg/JointTrajectory",
     "RIHS01_179b33eba59d676f6d967ac71fe35e7ca2f64b2f3928f4a018cec115e213796e"),
])
def test_the_bags_type_hashes_are_jazzys(type_name, jazzy):
    """The topic_type_hash the bag writes for each type is ROS 2 Jazzy's own (issue 25
    quotes them from Jazzy): the vendored tf2_msgs/TFMessage's as well as the wheels'."""
    assert bag_schemas.type_hash(type_name) == jazzy


def test_the_file_carries_rosbag2s_metadata_record_and_statistics(written, d3):
    """As a bag recorded on Jazzy: a "rosbag2" metadata record (ROS_DISTRO, and the bag's
    metadata.yaml as serialized_metadata), and a Statistics record that counts every
    channel's messages."""
    data, _ = d3
    summary, bag = written
    path = summary.path
    with open(path, "rb") as f:
        records = list(make_reader(f).iter_metadata())
    (record,) = [r for r in records if r.name == "rosbag2"]
    assert record.metadata["ROS_DISTRO"] == "jazzy"
    information = yaml.safe_load(record.metadata["serialized_metadata"])
    assert information["ros_distro"] == "jazzy" and information["version"] == 9
    assert information["storage_identifier"] == "mcap"
    assert information["relative_file_paths"] == [path.name]
    by_topic = {t["topic_metadata"]["name"]: t for t in information["topics_with_message_count"]}
    assert {t: e["message_count"] for t, e in by_topic.items()} == summary.message_counts
    assert information["message_count"] == sum(summary.message_counts.values())
    stats = bag.summary.statistics
    assert stats.message_count == information["message_count"]
    channels = {c.id: c.topic for c in bag.summary.channels.values()}
    assert {channels[i]: n for i, n in stats.channel_message_counts.items()} == \
        summary.message_counts


def test_a_bag_directory_is_read_back_by_rosbags(d3, tmp_path):
    """`locoman export --bag-dir`'s bag, read by an independent reader (the rosbags
    package, with its own Jazzy type store; our LatchCommand from the bag's schema):
    metadata.yaml, every connection's type, hash and QoS, and the messages against the
    plan."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from locoman_planner.report.bag import write_bag_dir

    data, _ = d3
    written = write_bag_dir(d3[1], tmp_path / "d3_bag", BagOptions(start_time_ns=START_NS))
    assert written.ok, written.message
    assert sorted(p.name for p in (tmp_path / "d3_bag").iterdir()) == ["d3_bag_0.mcap",
                                                                       "metadata.yaml"]
    with AnyReader([tmp_path / "d3_bag"],
                   default_typestore=get_typestore(Stores.ROS2_JAZZY)) as reader:
        assert reader.message_count == sum(written.value.message_counts.values())
        assert reader.start_time == START_NS
        connections = {c.topic: c for c in reader.connections}
        assert {t: c.msgtype for t, c in connections.items()} == TOPICS
        for topic, connection in connections.items():
            assert connection.digest == bag_schemas.type_hash(TOPICS[topic])
            (qos,) = connection.ext.offered_qos_profiles
            assert qos.durability.name.lower() == (
                "volatile" if topic in ("/joint_states", "/tf") else "transient_local")
        read = {topic: [(stamp, reader.deserialize(raw, c.msgtype)) for c, stamp, raw
                        in reader.messages(connections=[connections[topic]])]
                for topic in ("/joint_states", "/locoman/latch_events")}
    names, points = data["trajectory"]["joint_names"], data["trajectory"]["points"]
    assert len(read["/joint_states"]) == len(points)
    for (stamp, state), point in zip(read["/joint_states"], points):
        assert stamp == START_NS + _ns(point["time_from_start"])
        order = [list(state.name).index(n) for n in names]
        assert [float(state.position[i]) for i in order] == point["positions"]
    events = [(stamp, e.interface_a, e.interface_b, e.rotation_index, e.latch)
              for stamp, e in read["/locoman/latch_events"]]
    assert events == [(START_NS + _ns(c["time_from_start"]), c["interface_a"], c["interface_b"],
                       c["rotation_index"], c["latch"]) for c in data["latch_commands"]]


# The type hashes of control_msgs 5.8.0 (ros-controls/control_msgs, branch jazzy), whose
# definitions src/control_msgs vendors byte for byte, as rosidl computed them from that
# release's files when they were vendored.
FOLLOW_JOINT_TRAJECTORY = "RIHS01_738ebcb7a2d7cfa42f9f1001cc99ce3a4383d1cfe508015d9be8485e4b1c66f6"
JOINT_TOLERANCE = "RIHS01_c254f9cece0f3b733017b6990fd46d1326e25242d6b8844398c97d9a88e7d648"


def test_the_vendored_control_msgs_hash_as_jazzys_release():
    """JointTolerance's hash computed here from its description (bag_schemas), and
    FollowJointTrajectory's as the build's rosidl generator wrote it."""
    import json

    from ament_index_python.packages import get_package_share_directory

    assert bag_schemas.type_hash("control_msgs/msg/JointTolerance") == JOINT_TOLERANCE
    share = get_package_share_directory("control_msgs")
    generated = json.loads(open(f"{share}/action/FollowJointTrajectory.json").read())
    hashes = {h["type_name"]: h["hash_string"] for h in generated["type_hashes"]}
    assert hashes["control_msgs/action/FollowJointTrajectory"] == FOLLOW_JOINT_TRAJECTORY
    assert hashes["control_msgs/msg/JointTolerance"] == JOINT_TOLERANCE


def test_a_detachs_bag_and_report_show_the_assembly_it_leaves(tmp_path):
    """R1 on the gallery: the MAR parks arm_r and the torso's mount unlatches it. The
    timeline and the report name the change at the unlatch; the bag publishes the one-arm
    MAR's URDF then, after the whole MAR's at the start."""
    from project_paths import ROOT

    from locoman_planner.contact.goal import DETACH, RECONFIGURE_TASK
    from locoman_planner.model.scene import load_scene
    from locoman_planner.report.data import ReportOptions, report_data
    from locoman_planner.ros.conversions import plan_msg
    from locoman_planner.ros.fields import to_data

    scene = load_scene(ROOT / "config" / "scenes" / "mirror_gallery.yaml")
    goal = TaskGoal(RECONFIGURE_TASK, ContactState.initial(scene), seed=1,
                    reconfiguration=DETACH, module_id="arm_r", place_support="backplane/pp4p0")
    result = TaskPlanner(scene, TaskOptions()).plan(goal, Progress(60))
    assert result.ok, result.message
    timeline = Timeline.build(scene, to_data(plan_msg(scene, result.value.plan))).value
    unlatch = result.value.plan.latches[-1].time
    assert timeline.assembly_changes() == [(unlatch, "torso_arm_l")]
    summary = report_data(timeline, ReportOptions())["summary"]
    assert summary["assembly"] == f"mar \u2192 torso_arm_l at {unlatch:.2f} s"
    outcome = write_mcap(timeline, tmp_path / "R1.mcap", BagOptions(start_time_ns=START_NS))
    assert outcome.ok, outcome.message
    (first, whole), (then, one_arm) = Bag(tmp_path / "R1.mcap").on("/robot_description")
    assert whole.data == timeline.urdf_text and first.log_time == START_NS
    assert then.log_time == START_NS + round(unlatch * 1e9)
    assert "arm_r_j1" in whole.data and "arm_r_j1" not in one_arm.data
    assert "arm_l_j1" in one_arm.data
