"""The core's ``logging`` records reach a node's rclpy logger at their level."""

import logging

from locoman_common.ros.runtime import RclpyLogHandler, bridge_core_logging


class RecordingLogger:
    """Stands in for an rclpy logger: keeps (level, message)."""

    def __init__(self):
        self.lines = []

    def __getattr__(self, level):
        return lambda message: self.lines.append((level, message))


def test_each_level_goes_to_the_matching_rclpy_level():
    ros = RecordingLogger()
    logger = logging.getLogger("locoman_planner.test_bridge")
    logger.handlers, logger.propagate = [RclpyLogHandler(ros)], False
    logger.setLevel(logging.DEBUG)
    logger.debug("d %d", 1)
    logger.info("i")
    logger.warning("w")
    logger.error("e")
    logger.critical("c")
    assert [level for level, _ in ros.lines] == ["debug", "info", "warning", "error", "error"]
    assert ros.lines[0][1] == "locoman_planner.test_bridge: d 1"


def test_the_bridge_takes_the_planners_info_records_and_not_its_debug_ones():
    ros = RecordingLogger()
    bridge_core_logging(ros)
    core = logging.getLogger("locoman_planner.contact.task_planner")
    core.debug("not shown")
    core.info("planned")
    assert ros.lines == [("info", "locoman_planner.contact.task_planner: planned")]
