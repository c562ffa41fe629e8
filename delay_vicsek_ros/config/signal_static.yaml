# Sec. V.A, Fig. 4 (SpatialSignalSpreading2): static network (v0 = 0); the leader at the centre
# turns by φ = 0.1 at t = 0 and holds that heading.
/**:
  ros__parameters:
    n_particles: 1000
    flock_diameter: 20.0
    speed: 0.0
    noise: 0.0
    delay: 0
    boundary: open
    init: disc
    initial_headings: aligned
    leader_rule: hold
    leader_position: center
    turn_angle: 0.1
    leader_start: 0
    n_leaders: 1
    steps: 60
    record_every: 1
    seed: 0
