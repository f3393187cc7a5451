"""Compiled engines kept for reuse: one per configuration and backend (issue 19).

Taichi compiles the kernels of a ``@ti.data_oriented`` instance per instance, and a field or
kernel template argument allocated after the first launch sits in a new SNode tree, whose ids are
part of the offline cache's key.  So a second engine of one scene in a process does not even hit
the offline cache: it compiles cold (docs/performance.md, "Start-up": ~6 s against ~2.3 s warm for
the tiny run on the 2-core EPYC).  The harness therefore takes its engines, streaming TAMSD
accumulators and uniform-sample rows from here, keyed by what is compiled into them (shapes, flags,
the law's kind).  What a scene changes at run time -- the law's parameters, tc and v*, the seed,
T0, the sample times, the event-rate bound -- is a kernel argument or a field, so a reused engine
gives the bits of a new one (``tests/engine/test_pool.py``).

One process runs its tasks one after another, so an object handed out is not shared: whoever
takes one uses it before taking the next.  A backend restart (``backend.generation``) drops the pool.
"""

from __future__ import annotations

import numpy as np

from .. import backend

_pool: dict = {}
_generation = -1


def _slot(key, build):
    """The pooled object for ``key`` under the running backend, built by ``build()`` when missing."""
    global _generation
    if backend.generation() != _generation:  # fields of an earlier backend are gone
        _pool.clear()
        _generation = backend.generation()
    obj = _pool.get(key)
    if obj is None:
        obj = _pool[key] = build()
    return obj


def edmd(box, law, replicas: int = 1, *, regularization=None, max_event_rate: float | None = None,
         **compiled):
    """An :class:`~gg_taichi.engine.EDMD` for ``box`` with ``law`` and ``regularization`` set
    (:meth:`EDMD.configure`), reused when one with the same compiled configuration exists.

    ``compiled``: the other EDMD arguments (cell_factor, record_events, track_virial,
    momentum_tolerance), all compiled in.  Call ``initialize`` (or ``set_state``) next."""
    from .edmd import EDMD
    from .restitution import Regularization

    reg = regularization if regularization is not None else Regularization()
    key = _edmd_key(box, law, replicas, reg, compiled)
    eng = _slot(key, lambda: EDMD(box, law, replicas=replicas, regularization=reg,
                                  max_event_rate=max_event_rate, **compiled))
    eng.configure(law, reg, max_event_rate)
    return eng


def _edmd_key(box, law, replicas, reg, compiled) -> tuple:
    """What is compiled into an EDMD: the box (N, L, a, m), R, the law's kind, which rules are on,
    the cell factor, the event log, the virial, the momentum tolerance, the scan's and the output
    loops' forms."""
    from . import edmd, prediction

    # and the module switches the constructor reads (tests force the branchy scan through GATHER_MAX_N)
    return ("edmd", box, int(replicas), law.kind, reg.tc is not None, reg.v_star is not None,
            tuple(sorted(compiled.items())), prediction.GATHER_MAX_N, edmd.SERIAL_OUTPUT_SIZE)


def holds_edmd(box, law, replicas: int = 1, *, regularization=None, max_event_rate=None, **compiled) -> bool:
    """Whether :func:`edmd` with these arguments would reuse a compiled engine (nothing is built)."""
    from .restitution import Regularization

    reg = regularization if regularization is not None else Regularization()
    return backend.generation() == _generation and _edmd_key(box, law, replicas, reg, compiled) in _pool


def tamsd_stream(replicas: int, n_particles: int, n_uniform: int, lag_steps, length_steps, levels,
                 window: int, dtype=np.float64):
    """An empty :class:`~gg_taichi.engine.tamsd_stream.TamsdStream` for these grids (reused, reset)."""
    from .tamsd_stream import TamsdStream

    args = (int(replicas), int(n_particles), int(n_uniform), tuple(int(m) for m in lag_steps),
            tuple(int(k) for k in length_steps), tuple(int(l) for l in levels), int(window), np.dtype(dtype).str)
    stream = _slot(("tamsd",) + args, lambda: TamsdStream(replicas, n_particles, n_uniform, lag_steps,
                                                          length_steps, levels, window, dtype=dtype))
    stream.reset()
    return stream


def uniform_rows(replicas: int, rows: int, n_particles: int, dtype):
    """The device rows of :meth:`~gg_taichi.engine.edmd.SampleBlock.uniform_rows` (reused: the event
    loop's kernel takes them as a template argument, compiled per field)."""
    from .edmd import SampleBlock

    key = ("rows", int(replicas), max(int(rows), 1), int(n_particles), np.dtype(dtype).str)
    return _slot(key, lambda: SampleBlock.uniform_rows(replicas, rows, n_particles, dtype))


def size() -> int:
    """Objects held (for tests and the progress line)."""
    return len(_pool)
