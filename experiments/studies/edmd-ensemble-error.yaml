# Speed against error of the EDMD ensemble size (make edmd-ensemble-error): the paper's scene
# (experiments/fig2-constant-eps.yaml: eps = 0.8, phi = 0.0654, T0 = 1) for N x R points at
# fixed phi, to t = 3e4 (~940 tau0).  Errors of Haff's tau0 (fit over [2 tau_c, 3 tau0]) and
# of the TAMSD's Delta-exponent (over [10 tau0, t/10]) against the pooled estimate of the
# other points, with the jackknife SE over replicas as the floor.  The default specs use
# N = 1000 x 4 replicas.
study: edmd-ensemble-error
scene: ../fig2-constant-eps.yaml
set:
  sampling.t_end: 3.0e4
  sampling.log_samples: 150
  sampling.uniform_dt: 10.0
  sampling.uniform_t_max: 3.0e4
  output.trajectories: false
n_particles: [250, 500, 1000, 2000]
replicas: [2, 4, 8]
haff_t_min_tau_c: 2.0
haff_t_max_tau0: 3.0
lag_min_tau0: 10.0
lag_max_fraction: 0.1
n_lags: 12
