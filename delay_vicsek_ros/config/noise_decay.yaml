# Sec. IV, Fig. 3b,d: an initially fully polarized flock whose polarization decays under noise
# η = 0.1 (no leader); decay time defined by Φ(t_R) = 1/e.
/**:
  ros__parameters:
    n_particles: 30
    flock_diameter: 6.0
    speed: 0.5
    noise: 0.1
    delay: 0
    boundary: open
    init: disc
    initial_headings: aligned
    leader_rule: none
    steps: 3000
    record_every: 1
    seed: 0
