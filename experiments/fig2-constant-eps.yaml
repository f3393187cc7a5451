# Reproduces the paper's Fig. 2 (constant restitution eps = 0.8): the ensemble MSD
# crossing over from ballistic t^2 to the logarithmic law, and the time-averaged MSD
# ~ Delta / t (upper panel), with its aging ~ 1/t at fixed Delta (lower panel).
# Scene of the paper: N = 1000 spheres of unit radius and mass, L = 40 (phi = 0.065),
# T0 = 1, so tau_c(0) = 1.90, tau0 = 31.8 (kinetic theory), t_end ~ 3000 tau0.
name: fig2-constant-eps
model: edmd
system:
  n_particles: 1000
  box_length: 40.0
  radius: 1.0
  mass: 1.0
restitution:
  law: constant
  value: 0.8
initial:
  temperature: 1.0
  placement: random
sampling:
  t_end: 1.0e5
  log_samples: 150
  uniform_dt: 1.0
  uniform_t_max: 1.0e4
output:
  trajectories: log  # positions and velocities on the log grid (HCS monitor, velocity correlations): 29 MB
replicas: 4
seed: 2015
backend:
  arch: cpu
  precision: f64
