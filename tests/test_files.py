"""gg_taichi/files.py: outputs appear whole or not at all."""

import pytest

from gg_taichi.files import atomic_output, atomic_write


def test_write_replaces_whole_and_leaves_no_temporary(tmp_path):
    target = tmp_path / "sub" / "out.json"
    atomic_write(target, "old")
    atomic_write(target, "new")
    assert target.read_text() == "new"
    assert sorted(p.name for p in target.parent.iterdir()) == ["out.json"]


def test_a_failed_write_keeps_the_old_file_and_removes_the_temporary(tmp_path):
    target = tmp_path / "out.nc"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.nc"]


def test_the_temporary_carries_the_pid_the_stale_sweep_needs(tmp_path):
    import os

    with atomic_output(tmp_path / "x.nc") as tmp:
        assert tmp.parent == tmp_path and tmp.name == f".x.nc.tmp-{os.getpid()}"
        tmp.write_text("data")
    assert (tmp_path / "x.nc").read_text() == "data"
