# The paper's Fig. 2 scene with the time-averaged MSD of trajectories up to t = 1e5
# (~3000 tau0; uniform grid dt = 10, 1e4 samples): Delta/t over tau0 << Delta << t and
# the aging 1/t over three decades of t (issue 4 acceptance); the ballistic regime
# Delta < 10 is in fig2-constant-eps (dt = 1).
name: fig2-long-trajectories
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
  uniform_dt: 10.0
  uniform_t_max: 1.0e5
output:
  trajectories: log  # positions and velocities on the log grid (HCS monitor, velocity correlations); the TAMSD accumulates in the run
replicas: 4
seed: 2015
backend:
  arch: cpu
  precision: f64
