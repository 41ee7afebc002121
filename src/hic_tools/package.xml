<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>hic_tools</name>
  <version>0.1.0</version>
  <description>hic's tools: the recorder node, rosbag2 MCAP bags, check, replay, plot, demo, the run supervisor and the hic CLI (scripts/hic); the run configs in share/hic_tools/config.</description>
  <maintainer email="maintainers@hic.example.org">hic maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>hic_msgs</exec_depend>
  <exec_depend>hic_common</exec_depend>
  <exec_depend>hic_controller</exec_depend>
  <exec_depend>hic_sim</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
