"""Small scenes shared by the tests (YAML text): a spec the harness, the progress line and the
report tests run in seconds."""

from gg_taichi import specs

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


def small(**changes):
    """SMALL as a validated spec, with dotted-path ``changes`` ({"output.trajectories": False}, say)."""
    data = specs.parse_spec(SMALL).to_dict()
    for dotted, value in changes.items():
        *head, last = dotted.split(".")
        node = data
        for h in head:
            node = node.setdefault(h, {})
        node[last] = value
    return specs.parse_spec(data)


def haff_small(name: str = "haff-small", replicas: int = 4, trajectories: bool = False) -> str:
    """300 spheres at phi = 0.065, eps = 0.8 to t = 3e4 (~10 tau0) with a uniform grid: every Haff, MSD and
    TAMSD check of the report in ~10 s a replica."""
    return f"""
name: {name}
system: {{n_particles: 300, box_length: 26.7}}
restitution: {{law: constant, value: 0.8}}
sampling: {{t_end: 3.0e4, log_samples: 60, uniform_dt: 10.0, uniform_t_max: 3.0e4}}
output: {{trajectories: {str(trajectories).lower()}}}
replicas: {replicas}
seed: 3
backend: {{arch: cpu}}
"""


def run(spec_text: str, out):
    """Run a spec (YAML text) into the dataset ``out`` without progress lines; returns ``out``."""
    from gg_taichi import harness

    harness.run_spec(specs.parse_spec(spec_text), out, progress=False, log=lambda m: None)
    return out


def sbm_ultraslow(name: str, n_particles: int, t_end: float, log_samples: int, uniform_dt: float, replicas: int,
                  seed: int) -> str:
    """The ultraslow SBM (D0 = 2, tau0 = 25, tau_v0 = 2, exact integrator, dt cap 0.1) to t_end, with a uniform
    grid to t_end: the SBM's own checks and the SBM study's small scene."""
    return f"""
name: {name}
model: sbm
sbm: {{n_particles: {n_particles}, law: ultraslow, D0: 2.0, tau0: 25.0, tau_v0: 2.0, integrator: exact, dt: 0.1}}
sampling: {{t_end: {t_end}, log_samples: {log_samples}, uniform_dt: {uniform_dt}, uniform_t_max: {t_end}}}
replicas: {replicas}
seed: {seed}
backend: {{arch: cpu}}
"""
