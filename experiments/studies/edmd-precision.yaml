# f32 against f64 (make edmd-precision): the paper's scene (experiments/fig2-constant-eps.yaml,
# N = 1000 x 4 replicas, eps = 0.8, to t = 1e5 ~ 3100 tau0) and the same box at eps = 1 to
# t = 1e4 (~2.6e6 collisions per replica), each precision in its own process.  Recorded at
# every log-grid sample: the minimum pair gap (overlaps), T/T0 (energy drift at eps = 1), the
# momentum |P|/N against sqrt(T/m); Haff's tau0 of f32 against f64.
study: edmd-precision
scene: ../fig2-constant-eps.yaml
set:
  output.trajectories: false
  sampling.uniform_dt: null
  sampling.uniform_t_max: null
precisions: [f64, f32]
cases:
  - label: eps=0.8
  - label: eps=1
    set: {restitution.value: 1.0, sampling.t_end: 1.0e4, sampling.t_min: 1.0, sampling.log_samples: 300}
