"""Files written whole or not at all: a temporary beside the target, then a rename."""

from pathlib import Path


def atomic_write(path, text: str) -> Path:
    """Write ``text`` to ``path`` (parents created) through a hidden temporary and a rename,
    so a reader never sees half a file and an interrupted write leaves the old one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path
