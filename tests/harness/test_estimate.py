"""The run's cost before it runs (gg_taichi.harness.estimate): sizes, work, and the disk guard."""

import math

import pytest
from scenes import SMALL, small

from gg_taichi import cli, harness, specs
from gg_taichi.harness import estimate as est_mod
from gg_taichi.harness.estimate import estimate


def test_sizes_follow_the_schema():
    levels = {lv: estimate(small(**{"output.trajectories": lv})) for lv in ("none", "log", "uniform")}
    R, N, n_log, n_uni = 3, 120, 16, 61  # SMALL: 15 log samples + t = 0; uniform 0..30 by 0.5
    uniform = R * n_uni * N * 3 * 8  # 61 samples: one chunk in time
    log_trajectories = 2 * R * n_log * N * 3 * 8
    # the spec's text differs by the level's name: a few bytes
    assert levels["log"].dataset_bytes - levels["none"].dataset_bytes == pytest.approx(log_trajectories, abs=8)
    assert levels["uniform"].dataset_bytes - levels["log"].dataset_bytes == pytest.approx(uniform, abs=8)
    assert not hasattr(levels["none"], "scratch_bytes")  # the TAMSD accumulates in the run: no scratch file
    assert math.isclose(levels["log"].samples, len(set(specs.log_times(small())) | set(specs.uniform_times(small()))))
    assert n_uni == len(specs.uniform_times(small()))
    # 301 uniform samples: chunks of 256 in time, and HDF5 allocates the second one whole
    longer = {lv: estimate(small(**{"output.trajectories": lv, "sampling.t_end": 150.0, "sampling.uniform_t_max": 150.0}))
              for lv in ("log", "uniform")}
    assert longer["uniform"].dataset_bytes - longer["log"].dataset_bytes == pytest.approx(R * 512 * N * 3 * 8, abs=8)


def test_work_is_kinetic_theory_and_the_step_schedule():
    from gg_taichi.theory import collision_time, haff_time, rescaled_time

    spec = small()
    tau_c = collision_time(120, 19.7, 1.0, 1.0, 1.0)
    clock = rescaled_time(60.0, haff_time(tau_c, 0.8))  # Haff: tau_c(t) = tau_c(0) (1 + t/tau0)
    assert estimate(spec).work == pytest.approx(0.5 * 120 * 3 * clock / tau_c, rel=1e-12)
    elastic = small(**{"restitution.value": 1.0})
    assert estimate(elastic).work == pytest.approx(0.5 * 120 * 3 * 60.0 / tau_c, rel=1e-12)
    sbm = specs.parse_spec("name: s\nmodel: sbm\nsbm: {n_particles: 50, law: ultraslow, D0: 1.0, tau0: 10.0, "
                           "tau_v0: 1.0, dt: 0.5}\nsampling: {t_end: 10.0, times: [1.0, 2.0, 10.0]}\nreplicas: 2\nseed: 1\n")
    # steps: [0, 1] 2, [1, 2] 2, [2, 10] 16 of dt = 0.5
    assert estimate(sbm).work == 50 * 2 * (2 + 2 + 16) and estimate(sbm).unit == "particle-steps"


def test_check_prints_the_estimate(capsys, tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(SMALL)
    assert cli.main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "dataset " in out and "peak memory ~" in out and "run time ~" in out and "collisions" in out


def test_a_run_that_would_not_fit_the_disk_fails_at_once_and_writes_nothing(tmp_path, monkeypatch, capsys):
    class Usage:
        free = 10 << 20  # 10 MB free

    monkeypatch.setattr(est_mod.shutil, "disk_usage", lambda path: Usage)
    out = tmp_path / "data" / "x.nc"
    with pytest.raises(specs.SpecError, match=r"needs .* on disk .* has 10.5 MB free; free space, write elsewhere"):
        harness.run_spec(small(), out, progress=False, log=lambda m: None)
    assert not out.parent.exists()
    path = tmp_path / "s.yaml"
    path.write_text(SMALL)
    assert cli.main(["run", str(path), "-o", str(out), "--no-progress"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "on disk" in err[0] and not out.parent.exists()
