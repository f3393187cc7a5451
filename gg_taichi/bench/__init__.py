"""Benchmarks: :mod:`.cpu` (``make bench``: engine and SBM speed on this machine, medians, JSON) and
:mod:`.gpu` (``make bench-gpu``: a large ensemble on a GPU in f64 and f32 against one CPU thread).
Run as ``python -m gg_taichi.bench.cpu`` / ``python -m gg_taichi.bench.gpu``."""
