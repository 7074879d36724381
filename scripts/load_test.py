"""Load test: the replay, node and main-job tests run repeatedly with every core busy.

Starts one spinning process per core (``--busy``), then runs the selected tests
``--runs`` times in a row (each a fresh pytest process) and prints, per run, whether it
passed and how long it took, and a JSON summary. The busy processes are ended at the end
whatever happens.

    .venv/bin/python scripts/load_test.py [--runs 5] [--busy 2] [tests ...]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

DEFAULT_TESTS = [
    "tests/test_main_job.py",
    "tests/test_node.py",
    "tests/test_node_process.py",
    "tests/test_replay.py",
    "tests/test_worker_lifetime.py",
]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--busy", type=int, default=os.cpu_count() or 2, help="spinning processes")
    parser.add_argument("tests", nargs="*", default=DEFAULT_TESTS)
    args = parser.parse_args()
    spinners = [
        subprocess.Popen([sys.executable, "-S", "-c", "while True: pass"]) for _ in range(args.busy)
    ]
    runs = []
    try:
        for run in range(1, args.runs + 1):
            env = dict(
                os.environ,
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
                ROS_DOMAIN_ID=str(40 + run),
                ROS_LOG_DIR=tempfile.mkdtemp(prefix="ridepsd-load-"),
                MPLBACKEND="Agg",
            )
            start = time.perf_counter()
            done = subprocess.run(
                [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", *args.tests],
                env=env,
                capture_output=True,
                text=True,
            )
            seconds = time.perf_counter() - start
            summary = (done.stdout.strip().splitlines() or ["(no output)"])[-1]
            runs.append(
                {
                    "run": run,
                    "passed": done.returncode == 0,
                    "s": round(seconds, 1),
                    "summary": summary,
                }
            )
            print(
                f"run {run}: {'passed' if done.returncode == 0 else 'FAILED'} in "
                f"{seconds:.0f} s: {summary}",
                flush=True,
            )
            if done.returncode != 0:
                print(done.stdout[-4000:], file=sys.stderr)
    finally:
        for spinner in spinners:
            spinner.kill()
            spinner.wait()
    print(json.dumps({"busy_processes": args.busy, "tests": args.tests, "runs": runs}, indent=1))
    return 0 if all(r["passed"] for r in runs) else 1


if __name__ == "__main__":
    sys.exit(main())
