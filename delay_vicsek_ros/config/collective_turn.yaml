# Sec. III, Figs. 1-2 (trajectories, trajectoriesPol): a slowly turning leader at the front of
# a small, noiseless, fully polarized flock. Vary the delay with --set delay=0|1|5|20.
# ROS params-file layout: usable as `--ros-args --params-file` and by `delay-vicsek run`.
/**:
  ros__parameters:
    n_particles: 30
    flock_diameter: 3.0
    speed: 0.5
    noise: 0.0
    delay: 0
    boundary: open
    init: disc
    initial_headings: aligned
    leader_rule: turn
    leader_position: front
    leader_front_factor: 1.0
    turn_angle: 5.0e-5
    leader_start: 0
    n_leaders: 1
    steps: 1000
    record_every: 1
    seed: 0
