# Hard case: collapse-eps0.2 regularised by eps = 1 below the impact speed
# v_star = 1e-4 (the thermal speed stays above 1e-3 up to t_end).
# Expected outcome (measured): the run completes to t = 1e4, no overlap, zero momentum.
name: collapse-eps0.2-vstar
model: edmd
system: {n_particles: 1000, box_length: 24.08, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.2, v_star: 1.0e-4}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e4, log_samples: 60, t_min: 0.01}
output: {invariants: true, trajectories: log}  # log: the HCS monitor
engine: {max_events_per_particle_per_time: 1.0e4}
replicas: 2
seed: 1
backend: {arch: cpu, precision: f64}
