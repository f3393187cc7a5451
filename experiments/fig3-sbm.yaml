# The SBM counterpart of Fig. 3 (paper Eq. 8 with alpha = 1/6: T ~ t^(-5/3), D ~ t^(-5/6)),
# D(t) and tau_v(t) from kinetic theory of the fig3-viscoelastic scene (leading order in c1).
name: fig3-sbm
model: sbm
sbm:
  n_particles: 4000
  law: from_edmd
  integrator: exact  # exact transitions: one step per output sample (no dt cap)
  edmd:
    system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
    restitution: {law: viscoelastic, c1: 0.158, c2: 0.0150}
    initial: {temperature: 1.0}
sampling:
  t_end: 1.0e5
  log_samples: 150
  uniform_dt: 1.0
  uniform_t_max: 1.0e4
output: {trajectories: none}
replicas: 4
seed: 2016
backend: {arch: cpu}
