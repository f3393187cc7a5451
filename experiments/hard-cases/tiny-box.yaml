# Hard case: a box of fewer than 3 cells per side (L = 5, 2 cells), 4 spheres, elastic.
# Stresses: a sphere meets the same partner through several periodic images; the
# engine scans the 27 offsets with explicit image shifts (tiny-box mode).
# Invariants: no overlap, energy and momentum conserved.
name: tiny-box
model: edmd
system: {n_particles: 4, box_length: 5.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 1.0}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e3, log_samples: 30}
output: {invariants: true}
replicas: 2
seed: 3
backend: {arch: cpu, precision: f64}
