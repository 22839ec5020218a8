# sm_speed_supervisor beside the planar arm of examples/planar_arm_node.py (see the README,
# "Use the supervisor beside your controller"). Load with:
#   --ros-args --params-file examples/supervisor.yaml
# "/**/sm_speed_supervisor" matches the node in any namespace (e.g. -r __ns:=/arm).
/**/sm_speed_supervisor:
  ros__parameters:
    mode: lockstep          # one path_speed per (q_dot_d, q_dot_ds) pair, as soon as it is complete
    sample_time: 0.002      # s: the controller's sample time (eq. 22's Ts); a_f * Ts < 1
    a_f: 20.0               # rad/s: filter bandwidth (eq. 22); the chattering band (eq. 23) grows with it
    lambda_dot_d: 1.0       # 1/s: the path speed you want when no joint limit is in the way
    sigma_tolerance: 1.0e-9 # rad/s: what counts as sigma = 0 (eq. 17)
