"""Files written whole or not at all: a temporary beside the target, then a rename."""

import contextlib
import os
from pathlib import Path


@contextlib.contextmanager
def atomic_output(path):
    """Yield a temporary path beside ``path``; on success it is renamed onto ``path``,
    on any failure (or interruption) it is removed, so a reader never sees half a file
    and the old file stays.  The name ``.<name>.tmp-<pid>`` is the one the harness's
    sweep of temporaries left by killed runs recognises."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    try:
        yield tmp
        tmp.replace(path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write(path, text: str) -> Path:
    """Write ``text`` to ``path`` (parents created) through :func:`atomic_output`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_output(path) as tmp:
        tmp.write_text(text)
    return path
