# Hard case: near jamming, phi = 0.6 from an fcc lattice (N = 500), elastic, short run.
# Stresses: gaps of a few percent of a diameter, ~40 collisions per particle per unit
# time.  Invariants: no overlap, energy and momentum conserved.  Carnahan-Starling does
# not apply (phi > 0.545: the crystal branch); Z is reported.
name: dense-lattice-0.6
model: edmd
system: {n_particles: 500, box_length: 15.1688, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 1.0}
initial: {temperature: 1.0, placement: lattice}
sampling: {t_end: 20.0, log_samples: 30, t_min: 0.1}
output: {invariants: true}
replicas: 2
seed: 5
backend: {arch: cpu, precision: f64}
