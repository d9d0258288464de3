"""What several test modules share."""

import subprocess
import sys


def run_clapview(*args, env=None, cwd=None, timeout=600):
    """`python -m clapview ARGS` as a user runs it: exit code, stdout and stderr."""
    return subprocess.run([sys.executable, "-m", "clapview", *args], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=timeout)
