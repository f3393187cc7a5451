"""Code run in a new interpreter, for what it imports: no module of the test process counts there."""

import subprocess
import sys

#: a Python expression: the SciPy modules loaded so far, sorted
SCIPY_LOADED = "sorted(m for m in sys.modules if m.split('.')[0] == 'scipy')"


def printed(code: str, timeout: float = 120) -> list[str]:
    """The words ``code`` prints in a new interpreter (``sys`` imported first); its failure fails the test."""
    p = subprocess.run([sys.executable, "-c", "import sys; " + code], capture_output=True, text=True, timeout=timeout)
    assert p.returncode == 0, p.stderr
    return p.stdout.split()
