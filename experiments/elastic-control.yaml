# Ergodic control (eps = 1): normal diffusion at constant temperature, where the
# time-averaged MSD equals the ensemble MSD, <delta^2(Delta)> = <R^2(Delta)>.
name: elastic-control
model: edmd
system:
  n_particles: 1000
  box_length: 40.0
restitution:
  law: constant
  value: 1.0
initial:
  temperature: 1.0
sampling:
  t_end: 1.0e4
  log_samples: 100
  uniform_dt: 1.0
  uniform_t_max: 1.0e4
output:
  trajectories: none
replicas: 4
seed: 2017
backend:
  arch: cpu
