# Hard case: dense elastic start, phi = 0.5 from an fcc lattice (N = 500 = 4 x 5^3).
# Stresses: ~20 collisions per particle per unit time, many near-contact pairs.
# Invariants: no overlap, energy and momentum conserved (eps = 1).  phi = 0.5 lies in
# the fluid-solid coexistence range (0.494-0.545): the fcc start stays crystalline over
# the run (measured Z = 9.5, against the fluid branch's Carnahan-Starling 13.0), so
# Carnahan-Starling does not apply; see dense-lattice-0.45 for the fluid check.
name: dense-lattice-0.5
model: edmd
system: {n_particles: 500, box_length: 16.1199, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 1.0}
initial: {temperature: 1.0, placement: lattice}
sampling: {t_end: 50.0, log_samples: 40, t_min: 0.1}
output: {invariants: true}
replicas: 2
seed: 5
backend: {arch: cpu, precision: f64}
