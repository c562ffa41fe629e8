# Demo (`delay-vicsek demo`): linear response to biased leaders (Sec. VI, Fig. 8) at N = 1000:
# periodic box at ρ0 = 4, η = 0.1, v0 = 0.5, τ = 2; from t_I = 1000 on N_L = 50 random leaders
# turn by φ = 0.1 rad per step on top of the Vicsek rule (σ = φ N_L / N = 0.005), 4000 steps.
/**:
  ros__parameters:
    n_particles: 1000
    boundary: periodic
    density: 4.0
    box_size: 0.0
    speed: 0.5
    noise: 0.1
    delay: 2
    init: uniform
    initial_headings: aligned
    leader_rule: bias
    n_leaders: 50
    turn_angle: 0.1
    leader_start: 1000
    steps: 4000
    record_every: 1
    seed: 0
