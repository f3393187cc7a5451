# Reproduces the paper's Fig. 3 and Fig. S1 (viscoelastic restitution
# eps(v) = 1 - c1 v^(1/5) + c2 v^(2/5)): T ~ t^(-5/3), <R^2> ~ t^(1/6), and the
# time-averaged MSD between the bounds Delta^(7/6)/t and Delta/t^(5/6).
# How c1, c2 were chosen: Fig. S1's theory curve uses tau0 = 25, tau_v = 2, D0 = 2.
# In the paper's scene (N = 1000, L = 40, T0 = 1: tau_c(0) = 1.904) the leading-order
# viscoelastic cooling time is 1/tau0 = 0.4808 c1 (T0/m)^(1/10) / tau_c(0)
# (gg_taichi.theory.viscoelastic_tau0), so tau0 = 25 needs c1 = 0.158; c2 = 0.6 c1^2
# (Brilliantov-Poeschel ratio) = 0.0150.  tau_v(0) = 3 tau_c / 2 = 2.86 and
# D0 = T0 tau_v(0) / m = 2.86 follow from the scene; the fit of the full S10-S11
# expression to the data (analysis) gives the effective values to compare with (2, 2).
name: fig3-viscoelastic
model: edmd
system:
  n_particles: 1000
  box_length: 40.0
  radius: 1.0
  mass: 1.0
restitution:
  law: viscoelastic
  c1: 0.158
  c2: 0.0150
initial:
  temperature: 1.0
  placement: random
sampling:
  t_end: 1.0e5
  log_samples: 150
  uniform_dt: 1.0
  uniform_t_max: 1.0e4
output:
  trajectories: log  # positions and velocities on the log grid (HCS monitor, velocity correlations); the TAMSD accumulates in the run
replicas: 4
seed: 2016
backend:
  arch: cpu
  precision: f64
