# Nodes that `ctr-bringup` starts (each with --ros-args -r __node:=NAME --params-file FILE),
# and what `ctr-bringup --smoke` checks. Paths are relative to this file.
nodes:
  - name: haptic_sim
    executable: haptic_sim
    params_file: haptic_sim.yaml
smoke:
  topics:
    - name: /haptic/measured_cp
      type: geometry_msgs/msg/PoseStamped
      count: 100
  services:
    - name: /haptic_sim/restart
      type: std_srvs/srv/Trigger
