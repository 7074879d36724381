"""Benchmark: CPU per grid speed of today's precompute against an earlier commit.

Installs ``--baseline`` (a commit of this repository) into its own virtual environment
beside the current checkout's, then runs ``ridepsd precompute --speeds S --jobs 1`` of
each into empty cache folders, alternating, ``--runs`` times, and prints JSON: the CPU
seconds (user + sys of the child) of every run, their medians and the ratio.

    python scripts/precompute_side_by_side.py [--baseline 3054c38] [--runs 3]
        [--speeds 25,60,100,160,250,380]
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _install(commit: str, where: Path) -> Path:
    """A venv at ``where`` with the core of ``commit`` installed; returns its python."""
    source = where / "src"
    subprocess.run(
        ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(source), commit],
        check=True,
        capture_output=True,
    )
    subprocess.run([sys.executable, "-m", "venv", str(where / "venv")], check=True)
    python = where / "venv" / "bin" / "python"
    pip = [str(python), "-m", "pip", "install", "--quiet", "--disable-pip-version-check"]
    subprocess.run([*pip, "-c", str(ROOT / "constraints.txt"), "setuptools"], check=True)
    subprocess.run(
        [*pip, "-c", str(ROOT / "constraints.txt"), "--no-build-isolation", "-e", str(source)],
        check=True,
    )
    return python


def _cpu_seconds(python: Path, speeds: str, cache: Path) -> float:
    """CPU (user + sys) of one precompute in a child process."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1")
    subprocess.run(
        [
            str(python),
            "-m",
            "ridepsd.app.cli" if _layered(python) else "ridepsd.cli",
            "precompute",
            "--speeds",
            speeds,
            "--jobs",
            "1",
            "--cache-dir",
            str(cache),
        ],
        check=True,
        capture_output=True,
        env=env,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _layered(python: Path) -> bool:
    probe = subprocess.run([str(python), "-c", "import ridepsd.app.cli"], capture_output=True)
    return probe.returncode == 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--baseline", default="3054c38")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--speeds", default="25,60,100,160,250,380")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp(prefix="ridepsd-side-by-side-"))
    try:
        baseline = _install(args.baseline, work / "baseline")
        current = Path(sys.executable)
        times = {"baseline": [], "current": []}
        for run in range(args.runs):
            for name, python in (("baseline", baseline), ("current", current)):
                cache = work / f"cache-{name}-{run}"
                times[name].append(round(_cpu_seconds(python, args.speeds, cache), 2))
        n = len(args.speeds.split(","))
        medians = {k: statistics.median(v) for k, v in times.items()}
        print(
            json.dumps(
                {
                    "baseline_commit": args.baseline,
                    "speeds_kmh": args.speeds,
                    "cpu_s": times,
                    "median_cpu_s_per_speed": {k: round(v / n, 3) for k, v in medians.items()},
                    "speedup": round(medians["baseline"] / medians["current"], 3),
                },
                indent=1,
            )
        )
    finally:
        subprocess.run(
            [
                "git",
                "-C",
                str(ROOT),
                "worktree",
                "remove",
                "--force",
                str(work / "baseline" / "src"),
            ],
            capture_output=True,
        )
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
