"""What the run-level tests share: the repository's paths, a small run's flags, and running the benchmark CLI."""

import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


SHARED = ROOT.parent / "shared" / "menagerie"


SMALL = [
    "--experiments",
    "within",
    "--arms",
    "panda",
    "--depths",
    "1,2",
    "--seeds",
    "0",
    "--episodes",
    "2",
    "--demos",
    "2",
    "--epochs",
    "1",
    "--min-steps",
    "0",
]


def benchmark_command(out: Path, *args: str) -> list[str]:
    """The command line of ``benchmarks/run.py *args --out out``, in this interpreter."""
    return [sys.executable, str(ROOT / "benchmarks" / "run.py"), *args, "--out", str(out)]


def run_benchmark(out: Path, *args: str, timeout: int = 300, env: dict | None = None) -> subprocess.CompletedProcess:
    """``benchmarks/run.py *args --out out``; ``env``: variables set beside this process's environment."""
    return subprocess.run(
        benchmark_command(out, *args),
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
        env=None if env is None else {**os.environ, **env},
    )
