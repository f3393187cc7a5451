# Speed against error of the SBM integrators (make sbm-speed-error): the ultraslow law of
# Fig. S1's parameters (D0 = 2, tau0 = 25, tau_v0 = 2) to t = 200, integrated with the exact
# transitions of the time-dependent law (exact), with the coefficients frozen at each step's
# midpoint (midpoint) and with Euler-Maruyama (euler) for step caps dt = 0.02 ... 1.28, and
# with the exact integrator's default, no cap (dt = inf: one step per output interval of the
# merged log and uniform grids); errors of T, <R^2> and <delta^2> at t = 200 against the
# exact theory, and the worst <R^2> error over the log times in statistical floors.
study: sbm-speed-error
scene:
  name: sbm-speed-error
  model: sbm
  sbm: {n_particles: 20000, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0, integrator: exact}
  sampling: {t_end: 200.0, log_samples: 20, uniform_dt: 1.28, uniform_t_max: 199.68}
  output: {trajectories: false}
  replicas: 2
  seed: 2019
  backend: {arch: cpu}
dt: [0.02, 0.04, 0.08, 0.16, 0.32, 0.64, 1.28]
