# ductile — fracture demo: a brittle bar that breaks when pulled.
# The beam of the default scene, without gravity, cracking where its largest principal stress
# passes 10 kPa. Pull its free end along +x and it breaks across its length:
#   cargo run --release -- --ros-args --params-file config/fracture_demo.yaml
#   ros2 topic pub --once /ductile/applied_force ductile_msgs/msg/AppliedForce \
#     "{id: 1, vertex: -1, point: {x: 0.3, y: 0.0, z: 0.525}, radius: 0.04, force: {x: 50.0}}"
#   ros2 topic echo /ductile/fracture     # one FractureEvent per split (transient local)
# ~/reset restores the unbroken bar.
ductile:
  ros__parameters:
    gravity: [0.0, 0.0, 0.0]        # [m/s^2]
    damping:
      mass: 30.0                    # [1/s]
    fracture:
      enabled: true
      toughness: 1.0e4              # [Pa] largest principal stress a tet bears
      max_splits_per_step: 2
      seed: 1
    markers:
      stress_max: 20000.0           # [Pa] fixed colour scale up to twice the toughness
