<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ductile</name>
  <version>0.1.0</version>
  <description>Soft, elasto-plastic, breakable objects for robotics stacks: a ROS 2 node simulating them by corotated tetrahedral FEM, with colliders from the robot's URDF that follow TF.</description>
  <maintainer email="maintainers@ductile.invalid">ductile maintainers</maintainer>
  <license>Apache-2.0</license>

  <!-- Its users send and read ductile's messages (ros2 topic pub, rosbag2, RViz). -->
  <exec_depend>ductile_msgs</exec_depend>

  <export>
    <build_type>ament_cargo</build_type>
  </export>
</package>
