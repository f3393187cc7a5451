# Uniform-grid spacing of the time-averaged MSD (make tamsd-grid): the paper's scene
# (experiments/fig2-constant-eps.yaml, N = 1000 x 4 replicas, eps = 0.8) sampled every
# dt = 1 up to t = 1e4 (the default specs' grid), then analysed at spacing dt x 1 ... 32.
# Errors of <delta^2(Delta; t)> against the finest grid at Delta = 32 ... 2048 (tau0 ~ 32),
# with the SEM over replicas as the floor; cost = analysis wall time and peak memory.
study: tamsd-grid
scene: ../fig2-constant-eps.yaml
set:
  sampling.t_end: 1.0e4
  sampling.log_samples: 40
  sampling.uniform_dt: 1.0
  sampling.uniform_t_max: 1.0e4
  output.trajectories: false
factors: [1, 2, 4, 8, 16, 32]
lags: [32, 128, 512, 2048]
repeats: 3
