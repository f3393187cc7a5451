# Hard case: inelastic collapse at eps = 0.5 from phi = 0.30, no regularisation.
# Stresses: clustering and long collision chains; may or may not collapse.
# Invariants: no overlap, zero momentum.  Expected outcome (measured, N = 1000,
# 2 replicas): no collapse up to t = 1e4 (T/T0 ~ 1e-6, ~70 collisions per particle);
# if it does collapse the run stops with exit 3, as collapse-eps0.2.
name: collapse-eps0.5
model: edmd
system: {n_particles: 1000, box_length: 24.08, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.5}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e4, log_samples: 60, t_min: 0.01}
output: {invariants: true, trajectories: log}  # log: the HCS monitor
engine: {max_events_per_particle_per_time: 1.0e4}
replicas: 2
seed: 1
backend: {arch: cpu, precision: f64}
