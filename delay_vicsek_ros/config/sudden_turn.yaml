# Sec. IV, Fig. 3a,c (polarizationvarytau): the leader is kicked by φ = 1 at t = 0 and then
# follows the free dynamics; the polarization relaxes with t_R(τ) = t_R(0) + τ.
/**:
  ros__parameters:
    n_particles: 30
    flock_diameter: 6.0
    speed: 0.5
    noise: 0.0
    delay: 0
    boundary: open
    init: disc
    initial_headings: aligned
    leader_rule: kick
    leader_position: front
    leader_front_factor: 1.0
    turn_angle: 1.0
    leader_start: 0
    n_leaders: 1
    steps: 400
    record_every: 1
    seed: 0
