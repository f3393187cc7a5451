"""Small scenes shared by the tests (YAML text): a spec the harness, the progress line and the
report tests run in seconds."""

#: 120 spheres, 3 replicas to t = 60, log and uniform grids, trajectories: the harness's round trip
SMALL = """
name: small
system: {n_particles: 120, box_length: 19.7}
restitution: {law: constant, value: 0.8}
sampling: {t_end: 60.0, log_samples: 15, uniform_dt: 0.5, uniform_t_max: 30.0}
output: {trajectories: true}
replicas: 3
seed: 5
backend: {arch: cpu}
"""
