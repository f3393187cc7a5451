"""The progress line (gg_taichi.harness.progress): the engine loop's own rate and a fitted ETA."""

from gg_taichi import specs
from scenes import SMALL


def _progress(text, monkeypatch, clock):
    from gg_taichi.harness.progress import Progress

    monkeypatch.setattr("gg_taichi.harness.progress.time.perf_counter", lambda: clock[0])
    return Progress(specs.parse_spec(text), enabled=True)


def test_progress_rate_is_the_engine_loop_and_the_eta_follows_the_recent_pace(monkeypatch, capsys):
    clock = [100.0]
    bar = _progress(SMALL, monkeypatch, clock)
    bar.compiling()
    clock[0] += 20.0  # a 20 s compile: neither in the rate nor in the elapsed time
    f_of_t = bar.fraction
    # 10 s per 10 % of log time at first, then 40 s per 10 %: the ETA must follow the slow pace
    walls = [0, 10, 20, 60, 100, 140]
    fracs = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6]
    t_for = {f: bar.t_min * (bar.t_end / bar.t_min) ** f for f in fracs}
    for w, f in zip(walls, fracs):
        clock[0] = 120.0 + w
        bar(t_for[f], work=1000 * (w + 1), loop_s=0.5 * (w + 1))
        assert abs(f_of_t(t_for[f]) - f) < 1e-9
    assert abs(bar.eta() - 0.4 / (0.1 / 40.0)) < 1e-6  # 160 s left at 40 s per 10 %
    err = capsys.readouterr().err
    assert "compiling kernels" in err.splitlines()[0]
    assert "2e+03 collisions/s (engine loop)" in err  # 1000 per 0.5 s, not per wall second
    assert "nan" not in err and "inf" not in err


def test_progress_of_the_sbm_counts_particle_steps(monkeypatch, capsys):
    clock = [0.0]
    sbm = """name: s
model: sbm
sbm: {n_particles: 100, law: ultraslow, D0: 1.0, tau0: 10.0, tau_v0: 1.0, dt: 0.1}
sampling: {t_end: 10.0, log_samples: 5}
seed: 1
"""
    bar = _progress(sbm, monkeypatch, clock)
    bar(1.0, work=0, loop_s=0.0)  # the first sample: no rate yet, said so without a 0
    clock[0] = 1.0
    bar(10.0, work=4000, loop_s=0.002)
    err = capsys.readouterr().err
    assert "2e+06 particle-steps/s" in err and "0 collisions/s" not in err and "nan" not in err
