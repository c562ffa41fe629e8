# Sec. VI, Fig. 8 (LinearResp): N = 1000 in a periodic box at ρ0 = 4, η = 0.1, v0 = 0.5;
# after t_I = 10^4 steps N_L = 0.05 N random leaders get the bias φ (σ = φ N_L / N), and the
# curvature κ is averaged over 2·10^4 further steps.
/**:
  ros__parameters:
    n_particles: 1000
    boundary: periodic
    density: 4.0
    box_size: 0.0
    speed: 0.5
    noise: 0.1
    delay: 0
    init: uniform
    initial_headings: aligned
    leader_rule: bias
    n_leaders: 50
    turn_angle: 0.02
    leader_start: 10000
    steps: 30000
    record_every: 1
    seed: 0
