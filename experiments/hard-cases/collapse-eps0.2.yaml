# Hard case: inelastic collapse.  eps = 0.2 from a dense random start (phi = 0.30),
# no regularisation.  Stresses: collision counts that diverge in finite time.
# Invariants: no overlap, zero momentum at every sample taken.
# Expected outcome (measured): the engine detects the collapse at t ~ 2-3 (simulated
# time stalls while events run; round-off picks the instant: 3.2 on an Intel Xeon,
# 1.8 on an AMD EPYC), stops with exit 3 and a one-line message naming
# restitution.tc / restitution.v_star, and keeps every sample so far in a dataset
# marked complete = false.
name: collapse-eps0.2
model: edmd
system: {n_particles: 1000, box_length: 24.08, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.2}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 1.0e4, log_samples: 60, t_min: 0.01}
output: {invariants: true, trajectories: log}  # log: the HCS monitor
engine: {max_events_per_particle_per_time: 1.0e4}
replicas: 2
seed: 1
backend: {arch: cpu, precision: f64}
expect: {stop: collapse}  # the report passes it only if the stop is detected cleanly
