<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>qpicar_ros</name>
  <version>0.1.0</version>
  <description>
    Q-learning and DQN for the six-sonar QPiCar robot car in ROS 2: a pymunk
    simulator, a hardware driver, a discretiser, a crash-recovery node and a
    learning agent.
  </description>
  <maintainer email="qpicar@example.com">qpicar_ros developers</maintainer>
  <license>MIT</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <!-- Keys checked against ros/rosdistro rosdep/{base,python}.yaml for ubuntu noble. pymunk and torch
       (torch==2.13.0, the CPU wheel) are pip-only and left out: see the README's ROS-route paragraph. -->
  <exec_depend>python3-spidev-pip</exec_depend>
  <exec_depend>python3-smbus2</exec_depend>
  <exec_depend>python3-gpiozero</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
