# ductile — plasticity demo: a soft beam that bends and stays bent.
# The beam of the default scene, without gravity so that only your push bends it, with a
# yield strain of 0.2%: push its free end down for a second and it keeps most of the bend.
#   cargo run --release -- --ros-args --params-file config/plastic_demo.yaml
#   ros2 topic pub --once /ductile/applied_force ductile_msgs/msg/AppliedForce \
#     "{id: 1, vertex: -1, point: {x: 0.3, y: 0.0, z: 0.525}, radius: 0.03, force: {z: -2.0}, duration: {sec: 1}}"
# ~/reset brings it back straight (and clears the plastic strain).
/**:                                 # every node this file is given to, whatever its name and namespace
  ros__parameters:
    gravity: [0.0, 0.0, 0.0]        # [m/s^2] off: only the push bends the beam
    damping:
      mass: 30.0                    # [1/s] close to critical for the first bending mode
    plasticity:
      yield: 0.002                  # [-] flow above 0.2% elastic strain
      creep: 20.0                   # [1/s]
      max: 0.05                     # [-]
    markers:
      stress_max: 5000.0            # [Pa] fixed colour scale, so the residual stress (~2.7 kPa) shows
