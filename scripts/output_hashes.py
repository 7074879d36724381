"""Hashes of what the ROS side writes, to show a restructuring changed no output.

Runs ``ridepsd bag analyze`` on every bundled bag and the main job on ``run_a`` and
``measured_healthy`` (lock-stepped, so their outputs do not depend on the machine), then
hashes per topic the recorded messages (stamp and CDR bytes; the timer-driven
``/diagnostics`` left out), the CSV/JSON summaries, the estimate tables, the plots and
the main job's printed lines (those with wall-clock figures left out)::

    python scripts/output_hashes.py OUT_DIR            # writes OUT_DIR/hashes.json
    python scripts/output_hashes.py OUT_DIR --compare OTHER/hashes.json

Run it at two commits (``git worktree``) with the same warm predictor cache and compare.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]
BAGS = ("run_a", "awkward_b", "measured_healthy", "measured_damper")
MAIN_JOB_BAGS = ("run_a", "measured_healthy")
# printed lines that carry wall-clock figures
TIMED = ("replayed ", "first update ", "wrote ", "waiting for ", "the machine could not")


def _digest(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()[:16]


def _bag_hashes(path: Path) -> dict:
    from ridepsd_ros.bags import read_messages

    per_topic: dict[str, hashlib._Hash] = {}
    counts: dict[str, int] = {}
    for topic, _, stamp, raw in read_messages(path).messages:
        if topic == "/diagnostics":
            continue
        h = per_topic.setdefault(topic, hashlib.sha256())
        h.update(stamp.to_bytes(8, "little") + raw)
        counts[topic] = counts.get(topic, 0) + 1
    return {t: f"{counts[t]} {h.hexdigest()[:16]}" for t, h in sorted(per_topic.items())}


def _files(folder: Path, pattern: str) -> dict:
    return {
        str(p.relative_to(folder)): _digest(p.read_bytes())
        for p in sorted(folder.glob(pattern))
        if p.is_file() and not p.suffix == ".mcap" and "outputs" not in p.parts
    }


def run(out: Path) -> dict:
    out.mkdir(parents=True, exist_ok=True)
    python = sys.executable
    hashes: dict = {}
    for bag in BAGS:
        target = out / bag
        subprocess.run(
            [
                python,
                "-m",
                "ridepsd_ros.bag_cli",
                "analyze",
                str(HERE / "bags" / bag),
                "--out",
                str(target),
            ],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        hashes[f"analyze {bag}"] = {
            "messages": _bag_hashes(target),
            "files": _files(out, f"{bag}.*") | _files(out, f"{bag}.estimate/*"),
        }
    for bag in MAIN_JOB_BAGS:
        target = out / f"main_job_{bag}"
        printed = subprocess.run(
            [
                python,
                "-m",
                "ridepsd_ros.main_job",
                "--bag",
                str(HERE / "bags" / bag),
                "--out",
                str(target),
                "--rate",
                "1000",
            ],
            check=True,
            capture_output=True,
            text=True,
        ).stdout.splitlines()
        kept = [line for line in printed if not line.startswith(TIMED)]
        hashes[f"main job {bag}"] = {
            "messages": _bag_hashes(target / "outputs"),
            "files": _files(target, "**/*"),
            "printed": f"{len(kept)} {_digest(chr(10).join(kept).encode())}",
        }
    (out / "hashes.json").write_text(json.dumps(hashes, indent=1, sort_keys=True))
    return hashes


def compare(ours: dict, theirs: dict) -> list[str]:
    differ = []
    for run_name in sorted(set(ours) | set(theirs)):
        a, b = ours.get(run_name, {}), theirs.get(run_name, {})
        for part in sorted(set(a) | set(b)):
            x, y = a.get(part), b.get(part)
            if isinstance(x, dict) or isinstance(y, dict):
                x, y = x or {}, y or {}
                differ += [
                    f"{run_name}: {part} {k}"
                    for k in sorted(set(x) | set(y))
                    if x.get(k) != y.get(k)
                ]
            elif x != y:
                differ.append(f"{run_name}: {part}")
    return differ


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out")
    parser.add_argument("--compare", help="a hashes.json from another commit")
    args = parser.parse_args()
    hashes = run(Path(args.out))
    count = sum(len(v) for r in hashes.values() for v in r.values() if isinstance(v, dict))
    print(f"{count} hashes in {args.out}/hashes.json")
    if args.compare:
        differ = compare(hashes, json.loads(Path(args.compare).read_text()))
        print("identical" if not differ else "DIFFERENT:\n" + "\n".join(differ))
        return 1 if differ else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
