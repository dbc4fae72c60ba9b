<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>locoman_common</name>
  <version>0.1.0</version>
  <description>What locoman's planner and validator share: error codes, robot, scene and URDF files read into plain data, contact states, and the ROS plumbing of its nodes. No planning and no physics.</description>
  <maintainer email="locoman@example.org">locoman developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>locoman_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
