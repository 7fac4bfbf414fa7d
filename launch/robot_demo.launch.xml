<!-- The robot demo's scene: ros2 launch ductile robot_demo.launch.xml -->
<launch>
  <node pkg="ductile" exec="ductile" name="ductile" namespace="" output="screen">
    <param from="$(find-pkg-share ductile)/config/robot_demo.yaml"/>
  </node>
</launch>
