"""The executor's live Foxglove view: a WebSocket client speaking Foxglove's protocol sees
the served channels, subscribes to /joint_states and receives the robot's joint states
while a plan executes (CDR that rclpy decodes); a port already in use stops the executor at
start with a sentence."""

from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess

import pytest
from rclpy.serialization import deserialize_message
from ros_harness import ROOT, stop_process
from sensor_msgs.msg import JointState
from std_msgs.msg import String

from locoman_common.errors import ErrorCode
from locoman_planner.ros.client import LocomanClient
from locoman_planner.ros.conversions import plan_msg

pytestmark = [pytest.mark.ros, pytest.mark.slow]
EXE = ROOT / "install" / "locoman_planner" / "lib" / "locoman_planner" / "executor"
NS = "/foxglove_test"
MESSAGE_DATA = 0x01  # Foxglove WebSocket protocol: a binary message on a subscription
SERVED = {"/tf", "/tf_static", "/joint_states", "/robot_description", f"{NS}/scene_markers",
          f"{NS}/latch_events", f"{NS}/world_state"}


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def executor(port: int) -> subprocess.Popen:
    return subprocess.Popen([str(EXE), "--ros-args", "-r", f"__ns:={NS}", "--params-file",
                             str(ROOT / "config" / "executor.yaml"),
                             "-p", f"foxglove_port:={port}"],
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)




async def watch(port: int, topic: str, started, wanted: int) -> tuple[dict, list[bytes]]:
    """Connect, read the advertised channels, subscribe to ``topic`` and to
    /robot_description, call ``started()``, and collect ``wanted`` messages of ``topic``
    (their CDR payloads) and the one of /robot_description (latched: it was published
    before the client came)."""
    import websockets

    for _ in range(100):  # the executor binds its port as it starts
        try:
            connection = await websockets.connect(f"ws://127.0.0.1:{port}",
                                                  subprotocols=["foxglove.sdk.v1"])
            break
        except OSError:
            await asyncio.sleep(0.2)
    async with connection as ws:
        # One advertise of every channel, or one each when the client came while the
        # executor was still making them.
        channels = {}
        while not SERVED <= set(channels):
            message = json.loads(await asyncio.wait_for(ws.recv(), 30))
            if message["op"] == "advertise":
                channels.update({c["topic"]: c for c in message["channels"]})
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": [
            {"id": 7, "channelId": channels[topic]["id"]},
            {"id": 8, "channelId": channels["/robot_description"]["id"]}]}))
        await asyncio.to_thread(started)
        payloads = {7: [], 8: []}
        while len(payloads[7]) < wanted or not payloads[8]:
            # Long: on this 2-core machine, with the suite's other worker planning beside
            # it, 30 s once passed with no frame (2026-12-24).
            frame = await asyncio.wait_for(ws.recv(), 90)
            if isinstance(frame, bytes) and frame[0] == MESSAGE_DATA:
                subscription, _log_time = struct.unpack_from("<IQ", frame, 1)
                payloads[subscription].append(frame[13:])
        return channels, payloads


def test_a_foxglove_client_receives_joint_states_while_a_plan_executes(ros_node, walk,
                                                                        demonstrator):
    port = free_port()
    process = executor(port)
    try:
        client = LocomanClient(ros_node, NS, timeout=60.0)
        executing = []
        channels, payloads = asyncio.run(watch(
            port, "/joint_states",
            # At 2: seconds of motion, hundreds of joint states, on a loaded machine too.
            lambda: executing.append(client.execute_plan(plan_msg(demonstrator, walk),
                                                         time_scale=2.0)), 10))
        result = executing[0].result(60)
    finally:
        stop_process(process)
        output = process.stdout.read()
    assert result.error_code == ErrorCode.SUCCESS and result.completed, output
    assert set(channels) == SERVED
    assert channels["/joint_states"]["schemaName"] == "sensor_msgs/msg/JointState"
    assert channels["/joint_states"]["encoding"] == "cdr"
    states = [deserialize_message(p, JointState) for p in payloads[7]]
    (description,) = [deserialize_message(p, String) for p in payloads[8]]
    assert description.data.lstrip().startswith("<?xml") and "<robot" in description.data
    assert all(list(s.name) == list(demonstrator.robot.joint_names) for s in states)
    assert len({tuple(s.position) for s in states}) > 1  # it moved while we watched


def test_a_foxglove_port_in_use_stops_the_executor_at_start():
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        process = executor(taken.getsockname()[1])
        try:
            status = process.wait(60)
        finally:
            stop_process(process)
        output = process.stdout.read()
    assert status == 1, output
    assert "cannot serve Foxglove on 127.0.0.1" in output and "in use" in output
    assert "Traceback" not in output
