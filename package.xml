<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ridepsd</name>
  <version>0.2.0</version>
  <description>Predicted random vibration (PSDs, standard deviations) of a railway vehicle at its current speed on its current track class.</description>
  <maintainer email="maintainers@users.noreply.ridepsd.example">ridepsd maintainers</maintainer>
  <license>Apache-2.0</license>

  <buildtool_depend>ament_python</buildtool_depend>

  <!-- every interface and library the code imports -->
  <exec_depend>rclpy</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-threadpoolctl</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- the live view (ridepsd view): its web server; screenshots drive a chromium -->
  <exec_depend>python3-aiohttp</exec_depend>
  <exec_depend>python3-orjson</exec_depend>
  <!-- rosbags, mcap and mcap-ros2-support have no rosdep keys: pip, pinned in
       pyproject.toml's "ros" extra and constraints.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
