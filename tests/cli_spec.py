"""The small valid spec that the command-line tests run and the bad-input tests edit."""

GOOD = """name: tiny
system: {n_particles: 50, box_length: 14.5}
restitution: {law: constant, value: 0.9}
sampling: {t_end: 5.0, log_samples: 5}
replicas: 1
seed: 1
backend: {arch: cpu}
"""
