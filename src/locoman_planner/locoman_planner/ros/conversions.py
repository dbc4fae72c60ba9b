"""Conversions between the core's values and locoman_msgs / common_interfaces messages."""

from __future__ import annotations

import copy

import numpy as np
import pinocchio as pin
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose, TransformStamped, Vector3
from locoman_msgs.action import PlanTask
from locoman_msgs.msg import (
    ContactState,
    GraphEdge,
    GraphNode,
    Latch,
    LatchCommand,
    LocomotionGraph,
    Plan,
    PlanStep,
    SceneObject,
    Support,
    WorldState,
)
from locoman_msgs.srv import GetScene
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from locoman_common.errors import ErrorCode, Outcome
from locoman_common.ros.durations import duration_msg, seconds
from locoman_common.ros.state_messages import (
    assembly_name,
    contact_state_from_msg,
    parked_modules_msg,
    plan_start_from_msg,
    world_contact_from_msg,
)
from locoman_common.scene import Latch as SceneLatch
from locoman_common.scene import Scene
from locoman_common.state import ContactState as CoreContactState
from locoman_common.state import ReplayError, held_object_poses
from locoman_planner.contact.graph import SearchGraph
from locoman_planner.contact.plan import KINDS, LatchEvent, Step, TaskPlan
from locoman_planner.contact.replay import replay_states
from locoman_planner.contact.task_planner import TaskGoal
from locoman_planner.execution.world import WorldState as CoreWorldState
from locoman_planner.execution.world_check import RobotFields
from locoman_planner.motion.timing import Trajectory
from locoman_planner.ros.fields import set_fields
from tf2_msgs.msg import TFMessage


def pose_msg(placement: pin.SE3) -> Pose:
    msg = Pose()
    x, y, z = placement.translation
    msg.position.x, msg.position.y, msg.position.z = float(x), float(y), float(z)
    q = pin.Quaternion(placement.rotation)
    msg.orientation.x, msg.orientation.y = float(q.x), float(q.y)
    msg.orientation.z, msg.orientation.w = float(q.z), float(q.w)
    return msg


def initial_contact_state(scene: Scene) -> ContactState:
    start = scene.initial
    msg = ContactState(grounded_end_effector=start.grounded_end_effector,
                       base_support=start.base_support,
                       base_rotation_index=start.base_rotation_index)
    msg.joint_state.name = list(scene.robot.joint_names)
    msg.joint_state.position = [float(v) for v in start.q]
    return msg


def fill_scene_response(scene: Scene, response: GetScene.Response,
                        world: WorldState | None = None) -> GetScene.Response:
    """The scene, the robot, and the scene as it is now: ``world`` (the latest world state
    message, already checked by world_contact_from_msg; None = none came, the scene file's
    initial state). Supports' and objects' latched_to and the objects' poses are the
    world's; initial_state and latches keep the scene file's initial state."""
    robot = scene.robot
    response.robot, response.scene, response.frame_id = robot.name, scene.name, scene.frame_id
    response.gravity = Vector3(x=float(scene.gravity[0]), y=float(scene.gravity[1]),
                               z=float(scene.gravity[2]))
    now = world_contact_from_msg(scene, world) if world is not None else None
    if now is None or not now.ok:
        world = world_state_msg(scene, CoreWorldState.initial(scene), Time())
        now = Outcome.success(CoreContactState.initial(scene))
    response.world = world
    poses = object_poses_now(scene, now.value)
    partner = {}  # each latched SI -> what it is latched to, in the world
    for latch in world.latches:
        partner[latch.interface_a], partner[latch.interface_b] = latch.interface_b, latch.interface_a
    response.supports = [
        Support(id=s.id, body=s.body, si_type=s.si_type, pose=pose_msg(s.pose),
                latched_to=partner.get(s.id, "")) for s in scene.supports.values()]
    response.objects = [
        SceneObject(id=obj.id, mass=float(obj.mass), pose=pose_msg(poses[obj.id]),
                    interfaces=list(obj.interfaces),
                    latched_to=[partner.get(i, "") for i in obj.interfaces])
        for obj in scene.objects.values()]
    start = scene.initial
    response.latches = [Latch(interface_a=start.grounded_end_effector,
                              interface_b=start.base_support,
                              rotation_index=start.base_rotation_index)]
    response.latches += [Latch(interface_a=latch.interface, interface_b=latch.support,
                               rotation_index=latch.rotation_index)
                         for latch in scene.object_latches.values()]
    response.end_effectors = list(robot.end_effectors)
    response.end_effector_interfaces = list(robot.end_effectors)  # an EE's SI has its id
    response.joints = list(robot.joint_names)
    response.initial_state = initial_contact_state(scene)
    response.object_poses = [pose_msg(poses[o]) for o in scene.objects]
    return response


def object_poses_now(scene: Scene, state: CoreContactState) -> dict[str, pin.SE3]:
    """World pose of every object in ``state``: on its support, or held at the holding SI's
    pose for the state's joint positions; an object neither (which a checked state does not
    have) where the scene file starts it."""
    poses = {o: scene.object_pose(o) for o in scene.objects}
    poses.update(state.object_poses(scene))
    if state.grasp is not None:
        rooted = scene.robot.rooted(state.grounded_end_effector)
        data = rooted.model.createData()
        pin.framesForwardKinematics(rooted.model, data, rooted.to_model(state.q))
        poses.update(held_object_poses(scene, state.base_pose(scene), state.grasps(), rooted,
                                       data))
    return poses


def trajectory_msg(joint_names: list[str], trajectory: Trajectory) -> JointTrajectory:
    """A JointTrajectory of the physical joints, positions, velocities and accelerations
    filled at every sample."""
    msg = JointTrajectory(joint_names=list(joint_names))
    msg.points = [JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                       accelerations=a.tolist(), time_from_start=duration_msg(t))
                  for t, q, v, a in zip(trajectory.t, trajectory.q, trajectory.v, trajectory.a)]
    return msg


def contact_state_msg(scene: Scene, state: CoreContactState) -> ContactState:
    msg = ContactState(grounded_end_effector=state.grounded_end_effector,
                       base_support=state.base_support,
                       base_rotation_index=int(state.base_rotation_index))
    msg.joint_state.name = list(scene.robot.joint_names)
    msg.joint_state.position = [float(v) for v in state.q]
    if state.grasp is not None:
        msg.held_object = state.grasp.object_id
        msg.holding_end_effector = state.grasp.end_effector
        msg.grasp_interface = state.grasp.interface
        msg.tip_rotation_index = int(state.grasp.rotation_index)
    return msg


def plan_msg(scene: Scene, plan: TaskPlan) -> Plan:
    kept = plan.kept_margins(scene.robot.velocity_limit, scene.robot.acceleration_limit)
    msg = Plan(robot=plan.robot, scene=plan.scene, cost=float(plan.cost),
               max_torque_ratio=float(plan.max_torque_ratio),
               max_wrench_ratio=float(plan.max_wrench_ratio), margin=float(plan.margin),
               velocity_margin=kept.velocity, acceleration_margin=kept.acceleration,
               torque_margin=kept.torque, wrench_margin=kept.wrench)
    msg.trajectory = trajectory_msg(scene.robot.joint_names, plan.trajectory)
    msg.latch_commands = [LatchCommand(time_from_start=duration_msg(e.time),
                                       interface_a=e.interface_a, interface_b=e.interface_b,
                                       rotation_index=int(e.rotation_index), latch=e.latch)
                          for e in plan.latches]
    msg.steps = [PlanStep(kind=KINDS[s.kind], phase=s.phase, contact_index=s.contact_index,
                          start_time=duration_msg(s.start_time), end_time=duration_msg(s.end_time),
                          grounded_end_effector=s.grounded_end_effector,
                          moving_end_effector=s.moving_end_effector,
                          from_interface=s.from_interface, to_interface=s.to_interface,
                          max_torque_ratio=float(s.max_torque_ratio), cost=float(s.cost),
                          max_wrench_ratio=float(s.max_wrench_ratio),
                          moving_end_effectors=list(s.movers()))
                 for s in plan.steps]
    msg.start = contact_state_msg(scene, plan.start)
    msg.end = contact_state_msg(scene, plan.end)
    # A plan made by the planner records its start's pairs; one built otherwise, what its
    # start implies.
    msg.start_latches = latches_msg(plan.start_latched or plan.start.latched_pairs())
    msg.assembly, msg.parked_modules = assembly_name(scene), parked_modules_msg(scene)
    return msg


def latches_msg(pairs) -> list[Latch]:
    return [Latch(interface_a=a, interface_b=b, rotation_index=int(r)) for a, b, r in pairs]


def task_goal_from_msg(scene: Scene, goal: PlanTask.Goal,
                       world: CoreContactState | None = None) -> Outcome[TaskGoal]:
    """The core's goal; a goal with no start (empty base_support) starts in ``world`` (the
    latest world state) when given, else in the scene's initial state. A goal's own start
    gives the robot only: the objects are where ``world`` has them (the scene file's
    initial placement without one)."""
    if world is not None and not goal.start.base_support:
        start = Outcome.success(copy.deepcopy(world))
    else:
        start = contact_state_from_msg(scene, goal.start,
                                       None if world is None else world.object_latches)
    if not start.ok:
        return start
    return Outcome.success(TaskGoal(
        task=int(goal.task), start=start.value, target_support=goal.target_support,
        target_rotation_index=int(goal.target_rotation_index),
        target_end_effector=goal.target_end_effector, object_id=goal.object_id,
        grasp_interface=goal.grasp_interface, place_support=goal.place_support,
        place_rotation_index=int(goal.place_rotation_index), end_effector=goal.end_effector,
        second_object_id=goal.second_object_id,
        second_grasp_interface=goal.second_grasp_interface,
        second_place_support=goal.second_place_support,
        second_place_rotation_index=int(goal.second_place_rotation_index),
        w_vertex=float(goal.w_vertex), w_edge=float(goal.w_edge),
        w_locomotion=float(goal.w_locomotion), w_manipulation=float(goal.w_manipulation),
        max_planning_time=float(goal.max_planning_time), seed=int(goal.seed),
        max_alternatives=int(goal.max_alternatives), include_graph=bool(goal.include_graph),
        margin=margin_from_msg(goal.margin), reconfiguration=int(goal.reconfiguration),
        module_id=goal.module_id, assembly=goal.assembly))


# PlanTask's and PlanPath's margin field: this value (the field's default) asks for the
# node's margin parameter.
DEFAULT_MARGIN_FIELD = -1.0


def margin_from_msg(value: float) -> float | None:
    """A goal's margin field: None for the node's default, else the value (the core checks
    its range)."""
    return None if value == DEFAULT_MARGIN_FIELD else float(value)


def graph_msg(graph: SearchGraph) -> LocomotionGraph:
    return LocomotionGraph(
        nodes=[GraphNode(grounded_end_effector=n.grounded_end_effector,
                         base_support=n.base_support, base_rotation_index=n.base_rotation_index,
                         cost=float(n.cost), expanded=n.expanded, on_path=n.on_path,
                         start=n.start, goal=n.goal) for n in graph.nodes],
        edges=[GraphEdge(parent=e.parent, child=e.child, moving_end_effector=e.moving_end_effector,
                         to_support=e.to_support, rotation_index=e.rotation_index,
                         status=e.status, cost=float(e.cost), on_path=e.on_path)
               for e in graph.edges])


def world_state_msg(scene: Scene, world: CoreWorldState, stamp) -> WorldState:
    """The world state message of ``world``, whose scene file's scene is ``scene``."""
    now = world.scene(scene)
    return WorldState(stamp=stamp, revision=int(world.revision), scene=scene.name,
                      robot=contact_state_msg(now, world.contact),
                      latches=[Latch(interface_a=a, interface_b=b, rotation_index=int(r))
                               for a, b, r in world.latched],
                      assembly=assembly_name(now), parked_modules=parked_modules_msg(now))


def with_objects(state: CoreContactState, object_latches: dict[str, SceneLatch]
                 ) -> CoreContactState:
    """``state`` with the objects where ``object_latches`` has them, but for the one it
    holds (modified in place, and returned)."""
    held = state.held_objects()
    state.object_latches = {o: latch for o, latch in object_latches.items() if o not in held}
    return state


def task_plan_from_msg(scene: Scene, msg: Plan, object_latches: dict) -> Outcome[TaskPlan]:
    """The core's plan from a Plan message; INVALID_GOAL with the reason when it does not
    fit the scene. The plan's start has the objects where its start_latches put them (the
    world it was planned in); a plan without them (made before the field) is taken to
    start with the objects at ``object_latches`` (where they are now). The end has them
    where the plan's latch commands leave them."""
    robot = scene.robot
    if msg.robot and msg.robot != robot.name or msg.scene and msg.scene != scene.name:
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"The plan is for {msg.robot or '?'} in {msg.scene or '?'}; this "
                               f"executor runs {robot.name} in {scene.name}.")
    if msg.assembly != assembly_name(scene):
        return Outcome.failure(ErrorCode.INVALID_GOAL,
                               f"The plan is for {robot.name} as assembly "
                               f"{msg.assembly or 'of its URDF'}; the robot is "
                               f"{assembly_name(scene) or 'its URDF'} now.")
    names = list(msg.trajectory.joint_names)
    points = msg.trajectory.points
    if sorted(names) != sorted(robot.joint_names) or not points:
        return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan's trajectory must have points "
                               f"and name every joint of {robot.name}.")
    order = [names.index(n) for n in robot.joint_names]
    try:
        columns = [np.array([list(getattr(p, field)) for p in points], dtype=float)[:, order]
                   for field in ("positions", "velocities", "accelerations")]
    except (IndexError, ValueError):
        return Outcome.failure(ErrorCode.INVALID_GOAL, "Every trajectory point needs a position, "
                               "a velocity and an acceleration per joint.")
    t = np.array([seconds(p.time_from_start) for p in points])
    if not all(np.all(np.isfinite(c)) for c in [t, *columns]) or np.any(np.diff(t) <= 0):
        return Outcome.failure(ErrorCode.INVALID_GOAL, "The plan's trajectory has a NaN or "
                               "infinite value, or its times do not strictly increase.")
    start = plan_start_from_msg(scene, msg, object_latches)
    if not start.ok:
        return start
    end = contact_state_from_msg(scene, msg.end)
    if not end.ok:
        return end
    kinds = {v: k for k, v in KINDS.items()}
    steps = [Step(kinds.get(int(s.kind), "transfer"), int(s.phase), int(s.contact_index),
                  seconds(s.start_time), seconds(s.end_time), s.grounded_end_effector,
                  s.moving_end_effector, s.from_interface, s.to_interface,
                  moving_end_effectors=tuple(s.moving_end_effectors)
                  if len(s.moving_end_effectors) > 1 else ())
             for s in msg.steps]
    latches = [LatchEvent(seconds(c.time_from_start), c.interface_a, c.interface_b,
                          int(c.rotation_index), bool(c.latch)) for c in msg.latch_commands]
    start_latched = start_pairs(msg)
    try:
        last = replay_states(scene, start.value, sorted(latches, key=lambda e: e.time),
                             [(s.start_time, s.grounded_end_effector) for s in steps],
                             t[-1:], start_latched)[0]
    except ReplayError as error:
        return Outcome.failure(ErrorCode.INVALID_GOAL, f"The plan does not fit {scene.name}: "
                               f"{error}.")
    with_objects(end.value, dict(last.object_latches))
    return Outcome.success(TaskPlan(msg.robot, msg.scene, Trajectory(t, *columns), latches,
                                    steps, start.value, end.value, float(msg.cost),
                                    float(msg.max_torque_ratio), float(msg.max_wrench_ratio),
                                    start_latched=start_latched, margin=float(msg.margin)))


def start_pairs(msg: Plan) -> tuple[tuple[str, str, int], ...]:
    """A Plan message's start_latches as sorted (SI, SI, rotation index) pairs, as
    TaskPlan.start_latched has them; () for a plan made before the field."""
    return tuple(sorted((latch.interface_a, latch.interface_b, int(latch.rotation_index))
                        for latch in msg.start_latches))


# --- the executor's outputs and the operator's world state ---------------------------------

def robot_fields_from_msg(msg: ContactState) -> RobotFields:
    """The robot's part of a world state message, as execution.world_check reads it."""
    return RobotFields(msg.grounded_end_effector, msg.base_support, int(msg.base_rotation_index),
                       list(msg.joint_state.name), [float(v) for v in msg.joint_state.position],
                       msg.held_object, msg.holding_end_effector, msg.grasp_interface,
                       int(msg.tip_rotation_index))


def world_latches_from_msg(msg: WorldState) -> list[tuple[str, str, int]]:
    return [(latch.interface_a, latch.interface_b, int(latch.rotation_index)) for latch in msg.latches]


def marker_array_msg(data: dict) -> MarkerArray:
    """A visualization_msgs/MarkerArray from report.bag_scene's plain data."""
    msg = MarkerArray()
    set_fields(msg, data)
    return msg


def tf_msg(edges, stamp: Time) -> TFMessage:
    """A tf2_msgs/TFMessage of report.bag_tf edges (one pose each, (7,) or (1, 7)) at
    ``stamp`` (builtin_interfaces/Time)."""
    message = TFMessage()
    for edge in edges:
        x, y, z, qx, qy, qz, qw = (float(v) for v in np.asarray(edge.poses).reshape(-1)[:7])
        t = TransformStamped(child_frame_id=edge.child)
        t.header.stamp, t.header.frame_id = stamp, edge.parent
        t.transform.translation.x, t.transform.translation.y = x, y
        t.transform.translation.z = z
        t.transform.rotation.x, t.transform.rotation.y = qx, qy
        t.transform.rotation.z, t.transform.rotation.w = qz, qw
        message.transforms.append(t)
    return message


def motion_from_msg(scene: Scene, msg: JointTrajectory) -> Outcome[tuple]:
    """Times (s), positions and velocities (N, nq; the robot's physical order) of a
    JointTrajectory that names every joint (the validator's simulated motion), or
    INTERNAL_ERROR when it does not."""
    names = list(msg.joint_names)
    if sorted(names) != sorted(scene.robot.joint_names) or len(msg.points) < 2:
        return Outcome.failure(ErrorCode.INTERNAL_ERROR,
                               f"The simulated motion has {len(msg.points)} samples of the "
                               f"joints {names}; at least 2 of {scene.robot.name}'s were "
                               "expected.")
    order = [names.index(n) for n in scene.robot.joint_names]
    try:
        q, v = (np.array([list(getattr(p, field)) for p in msg.points], dtype=float)[:, order]
                for field in ("positions", "velocities"))
    except (IndexError, ValueError):
        return Outcome.failure(ErrorCode.INTERNAL_ERROR, "The simulated motion lacks a position "
                               "or a velocity per joint at some sample.")
    return Outcome.success((np.array([seconds(p.time_from_start) for p in msg.points]), q, v))
