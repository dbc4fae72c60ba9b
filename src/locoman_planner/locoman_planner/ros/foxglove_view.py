"""The executor's live view in Foxglove: a Foxglove WebSocket server (the foxglove-sdk
package) that serves the executor's topics as it publishes them, with no ROS 2 install on
the viewer's side. In Foxglove: Open connection, Foxglove WebSocket, ws://HOST:PORT.

Each mirrored publisher is a channel of CDR messages with its ros2msg schema (the full
definition, as in a bag), so Foxglove decodes them as it decodes a ROS 2 bag. A message
goes to the channel as it is published (serialized once, not through DDS, so none is
lost on the way), stamped with the wall time. The latched topics (/tf_static,
/robot_description, the scene markers, the world state) keep their last message, sent to a
client as it subscribes: a viewer that connects late sees them, as a transient-local
subscriber would.
"""

from __future__ import annotations

import threading
import time

import foxglove
from rclpy.serialization import serialize_message

from locoman_common.ros.parameters import ConfigurationError
from locoman_planner.report import bag_schemas


class FoxgloveView(foxglove.ServerListener):
    """A Foxglove WebSocket server on ``host``:``port`` (0: any free port). Raises
    ConfigurationError (a sentence naming the parameters) when the port cannot be had."""

    def __init__(self, name: str, host: str, port: int) -> None:
        try:
            self.server = foxglove.start_server(name=name, host=host, port=port,
                                                server_listener=self)
        except RuntimeError as error:
            raise ConfigurationError(f"{name}: cannot serve Foxglove on {host}:{port} "
                                     f"(foxglove_port, foxglove_host): {error}") from None
        self.port = self.server.port
        self._latched: dict[int, bytes] = {}  # channel id -> its last message
        self._lock = threading.Lock()
        self._channels: list[foxglove.Channel] = []

    def mirror(self, publisher, latched: bool) -> MirroredPublisher:
        """``publisher`` (an rclpy Publisher) that also sends what it publishes here."""
        type_name = _type_name(publisher.msg_type)
        channel = foxglove.Channel(publisher.topic_name, message_encoding="cdr",
                                   schema=foxglove.Schema(
                                       name=type_name, encoding="ros2msg",
                                       data=bag_schemas.full_text(type_name).encode()))
        self._channels.append(channel)
        return MirroredPublisher(publisher, channel, self if latched else None)

    def keep(self, channel: foxglove.Channel, data: bytes) -> None:
        with self._lock:
            self._latched[channel.id()] = data

    def on_subscribe(self, client, channel) -> None:
        with self._lock:
            data = self._latched.get(channel.id)
        if data is not None:
            channel_object = next(c for c in self._channels if c.id() == channel.id)
            channel_object.log(data, log_time=time.time_ns(), sink_id=client.id)

    def stop(self) -> None:
        self.server.stop()
        for channel in self._channels:
            channel.close()


class MirroredPublisher:
    """An rclpy publisher whose messages also go to a Foxglove channel."""

    def __init__(self, publisher, channel: foxglove.Channel, keeper: FoxgloveView | None
                 ) -> None:
        self.publisher, self.channel, self.keeper = publisher, channel, keeper
        self.topic_name = publisher.topic_name

    def publish(self, message) -> None:
        self.publisher.publish(message)
        if self.channel.has_sinks() or self.keeper is not None:
            data = serialize_message(message)
            if self.keeper is not None:
                self.keeper.keep(self.channel, data)
            self.channel.log(data, log_time=time.time_ns())


def _type_name(message_type) -> str:
    """"pkg/msg/Name" of an rclpy message class."""
    return f"{message_type.__module__.split('.')[0]}/msg/{message_type.__name__}"
