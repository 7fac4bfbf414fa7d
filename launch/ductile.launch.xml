<!-- The node on its built-in scene, named ductile in namespace /sim:
     ros2 launch ductile ductile.launch.xml -->
<launch>
  <node pkg="ductile" exec="ductile" name="ductile" namespace="sim" output="screen">
    <param from="$(find-pkg-share ductile)/config/default.yaml"/>
  </node>
</launch>
