"""Helpers shared by the store tests: a two-point campaign that runs in a second, and the CLI as a user calls it."""

import subprocess
import sys

TWO_POINTS = """
models = ["linear"]
phi = [0.6, 0.62]
rates = [2e-2]
n = 60
strain = 0.3
transient = 0.1
"""


def run_cli(*arguments: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "jamrheo", *arguments], capture_output=True, text=True, timeout=600)
