# Hard case: two particles in a small periodic box (M = 3 cells per side), eps = 0.8.
# Stresses: repeated collisions of the same pair through periodic images.
# Invariants: no overlap, zero momentum at every sample.
name: tiny-n2
model: edmd
system: {n_particles: 2, box_length: 6.5, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e4, log_samples: 30}
output: {invariants: true}
replicas: 4
seed: 3
backend: {arch: cpu, precision: f64}
