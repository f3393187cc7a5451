# The SBM counterpart of Fig. 2 (paper Eq. 8, ultraslow case alpha = 0): D(t) and tau_v(t)
# from kinetic theory of the fig2-constant-eps scene (tau0 = 31.8, tau_v0 = D0 = 3.53: the
# Sonine tau_v(0) that the gas's velocity correlations support; tau_v: paper gives 2.86).
# Same <R^2> as the gas; a time-averaged MSD without the gas's ballistic term Xi (Eq. S3).
name: fig2-sbm
model: sbm
sbm:
  n_particles: 4000
  law: from_edmd
  integrator: exact  # exact transitions: one step per output sample (no dt cap)
  edmd:
    system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
    restitution: {law: constant, value: 0.8}
    initial: {temperature: 1.0}
sampling:
  t_end: 1.0e5
  log_samples: 150
  uniform_dt: 1.0
  uniform_t_max: 1.0e4
output: {trajectories: none}
replicas: 4
seed: 2015
backend: {arch: cpu}
