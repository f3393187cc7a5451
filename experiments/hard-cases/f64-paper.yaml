# Hard case: the f64 twin of f32-paper (same scene, seed and grid), the reference
# for the f32 run's Haff tau0 and invariants.
name: f64-paper
model: edmd
system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e5, log_samples: 80, t_min: 0.1}
output: {invariants: true}
replicas: 4
seed: 2015
backend: {arch: cpu, precision: f64}
