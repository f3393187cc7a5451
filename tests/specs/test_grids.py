"""The sampling grids (gg_taichi.specs.grids): t_min, log_times, uniform_times."""

from __future__ import annotations

import numpy as np
import pytest

from gg_taichi.specs import collision_time, log_times, parse_spec, t_min, uniform_times
from spec_cases import EDMD, SBM, SBM_FROM_EDMD, edit


def test_t_min_default_rule():
    spec = parse_spec(EDMD)  # t_end = 1e5, tau_c ~ 1.9
    assert t_min(spec) == pytest.approx(collision_time(spec) / 100)
    short = parse_spec(edit(edit(edit(EDMD, "sampling.t_end", 100.0), "sampling.uniform_t_max", 100.0),
                            "sampling.uniform_dt", 1.0))
    assert t_min(short) == pytest.approx(100.0 * 1e-5)
    assert t_min(parse_spec(edit(EDMD, "sampling.t_min", 0.5))) == 0.5
    sbm = parse_spec(SBM)  # tau_v0 = 2
    assert t_min(sbm) == pytest.approx(0.02)
    scene = parse_spec(SBM_FROM_EDMD)
    assert t_min(scene) == pytest.approx(min(collision_time(scene.sbm.edmd) / 100, 1e4 * 1e-5))


def test_log_times():
    spec = parse_spec(EDMD)
    lt = log_times(spec)
    assert len(lt) == 151 and lt[0] == 0.0 and lt[-1] == 1.0e5
    assert lt[1] == pytest.approx(t_min(spec))
    assert np.all(np.diff(lt) > 0)
    ratios = lt[2:] / lt[1:-1]
    assert np.allclose(ratios, ratios[0])
    one = parse_spec(edit(EDMD, "sampling.log_samples", 1))
    assert log_times(one).tolist() == [0.0, 1.0e5]
    explicit = parse_spec(edit(edit(EDMD, "sampling.log_samples"), "sampling.times", [1, 10, 100.5]))
    assert log_times(explicit).tolist() == [0.0, 1.0, 10.0, 100.5]
    assert explicit.sampling.times == (1.0, 10.0, 100.5)


def test_uniform_times():
    spec = parse_spec(EDMD)
    ut = uniform_times(spec)
    assert len(ut) == 10001 and ut[0] == 0 and ut[-1] == pytest.approx(1.0e4)
    assert np.allclose(np.diff(ut), 1.0)
    no_max = parse_spec(edit(edit(EDMD, "sampling.uniform_t_max"), "sampling.t_end", 50.0))
    assert uniform_times(no_max)[-1] == pytest.approx(50.0)
    odd = parse_spec(edit(EDMD, "sampling.uniform_t_max", 10.5))
    assert uniform_times(odd)[-1] == pytest.approx(10.0)
    # 0.1 * 3 is 0.30000000000000004: the grid still ends at k = 3
    tenth = parse_spec(edit(edit(EDMD, "sampling.uniform_dt", 0.1), "sampling.uniform_t_max", 0.3))
    assert len(uniform_times(tenth)) == 4
    assert uniform_times(parse_spec(edit(edit(EDMD, "sampling.uniform_dt"), "sampling.uniform_t_max"))) is None
