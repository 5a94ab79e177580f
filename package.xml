<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>dualpam</name>
  <version>0.1.0</version>
  <description>Trajectory tracking of a dual-PAM soft bending actuator with the adaptforward
    hysteresis compensator (cascaded PID, reference feedforward, adaptive outer gain), a
    simulated plant, DAQ drivers and MCAP recording.</description>
  <maintainer email="dualpam@example.org">dualpam developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-psutil</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>
  <exec_depend>python3-serial</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <!-- mcap, zstandard (bags), cma and ray (dualpam calibrate) have no rosdep keys in
       rosdistro (rosdep/python.yaml, 2026-08): pip installs them from requirements.txt -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
