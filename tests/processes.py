"""Linux's view of a test's processes, read from /proc: whether one still runs, and its children."""

import os


def state_and_parent(pid: int) -> tuple[str, int] | None:
    """(state letter, parent's pid) of process ``pid`` from /proc, None if it is gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()  # after the command's name, which may hold spaces
    except OSError:
        return None
    return fields[0], int(fields[1])


def alive(pid: int) -> bool:
    """Whether ``pid`` runs (a zombie, exited and not yet reaped, has ended)."""
    stat = state_and_parent(pid)
    return stat is not None and stat[0] != "Z"


def children(pid: int) -> set[int]:
    """The running child processes of ``pid``."""
    out = set()
    for entry in os.listdir("/proc"):
        stat = state_and_parent(int(entry)) if entry.isdigit() else None
        if stat is not None and stat[0] != "Z" and stat[1] == pid:
            out.add(int(entry))
    return out
