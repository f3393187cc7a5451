# Hard case: the paper scene (eps = 0.8) in single precision, to t = 1e5 (T/T0 ~ 1e-7).
# Stresses: f32 positions (ulp ~ 4e-6 at L = 40) and contact times.
# Invariants: overlaps stay at round-off, |P|/N small; Haff tau0 against the f64 run.
name: f32-paper
model: edmd
system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e5, log_samples: 80, t_min: 0.1}
output: {invariants: true}
replicas: 4
seed: 2015
backend: {arch: cpu, precision: f32}
