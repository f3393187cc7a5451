# Hard case: elastic gas (eps = 1) in single precision: energy drift and overlaps of
# f32 over ~500 collisions per particle, to compare with f64 (drift < 1e-10 there).
name: f32-elastic
model: edmd
system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 1.0}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e3, log_samples: 80, t_min: 0.1}
output: {invariants: true}
replicas: 4
seed: 2015
backend: {arch: cpu, precision: f32}
