# Hard case: dense elastic start below freezing, phi = 0.45 from an fcc lattice
# (N = 500).  The crystal melts within t ~ 5 (Z climbs from ~8 to its fluid value).
# Invariants: no overlap, energy and momentum conserved; pressure from the collision
# virial against Carnahan-Starling, Z_CS = (1 + phi + phi^2 - phi^3)/(1 - phi)^3 = 9.385
# (measured: 9.45 over t in [25, 50], +0.7 %).
name: dense-lattice-0.45
model: edmd
system: {n_particles: 500, box_length: 16.6961, radius: 1.0, mass: 1.0}
restitution: {law: constant, value: 1.0}
initial: {temperature: 1.0, placement: lattice}
sampling: {t_end: 50.0, log_samples: 40, t_min: 0.1}
output: {invariants: true}
replicas: 4
seed: 5
backend: {arch: cpu, precision: f64}
