# Hard case: deep cooling.  The paper scene (N = 1000, L = 40, eps = 0.8) until
# T/T0 < 1e-40 (t = 4e21, ~800 collisions per particle counting both partners).
# Stresses: the round-off momentum of the early collisions (~1e-17 per particle)
# overtakes the thermal speed near T ~ 1e-34 and then carries the whole gas across
# cells together (events explode, Haff's law fails).  The engine removes that drift
# -- a Galilean shift, invisible to the relative motion -- at any sample where it
# exceeds 1e4 ulp of the thermal speed; per-particle time stamps keep times well
# conditioned (each event is dt ~ tau_c(t) ~ t / 17 after its particle's stamp).
# Invariants: no overlap, |P|/N << sqrt(T/m), local tau0 within 5 % all the way.
# Expected outcome (measured): completes in ~20 s on 2 cores; local tau0 31.7-33.5 (theory 31.8).
# 8 replicas: with 4, the local-tau0 check's Student-t level over 115 intervals is 45 sigma
# and the check is inconclusive (its report says ~7 replicas decide it).
# f32 is refused for this scene (the predictor's (r.v)^2 leaves f32's normal range).
name: deep-cooling
model: edmd
system: {n_particles: 1000, box_length: 40.0, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 0.8}
initial: {temperature: 1.0, placement: random}
sampling: {t_end: 4.0e21, log_samples: 120, t_min: 1.0}
output: {invariants: true}
replicas: 8
seed: 7
backend: {arch: cpu, precision: f64}
