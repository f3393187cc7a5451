# Hard case: one particle.  No collision can ever happen; the event loop must still
# reach t_end through cell crossings alone, and the MSD must be ballistic, v^2 t^2.
name: tiny-n1
model: edmd
system: {n_particles: 1, box_length: 10.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e4, log_samples: 20}
output: {invariants: true}
replicas: 2
seed: 3
backend: {arch: cpu, precision: f64}
