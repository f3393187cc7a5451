# Haff's law across dissipation: T(t) and <R^2(t)> for five restitution
# coefficients in the paper's scene (tau0 = 6 tau_c / (1 - eps^2) from 5.1 to 574).
name: sweep-eps
model: edmd
system:
  n_particles: 1000
  box_length: 40.0
restitution:
  law: constant
  value: 0.8
initial:
  temperature: 1.0
sampling:
  t_end: 1.0e4
  log_samples: 80
output:
  trajectories: none
replicas: 4
seed: 2018
backend:
  arch: cpu
sweep:
  restitution.value: [0.5, 0.7, 0.8, 0.9, 0.99]
