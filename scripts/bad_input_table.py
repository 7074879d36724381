"""The bad-input sweep as a table: every case of ``tests/test_bad_input.py`` run in
process, with the exit code and the one line it printed (Markdown on stdout).

    .venv/bin/python scripts/bad_input_table.py [--out out/bad_input.md]

The test asserts each row (exit 2, one ``error:`` line naming the problem, nothing
half-written); this prints what a user sees.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from ridepsd.app.cli import main as ridepsd  # noqa: E402
from test_bad_input import CASES, _argv, _files  # noqa: E402  (the test's own table)


def run(case: str, files: dict) -> tuple[int, str]:
    """(exit code, the lines printed on stderr joined) of one case."""
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = ridepsd(_argv(case, files))
        except SystemExit as stop:
            code = stop.code
    lines = [line for line in err.getvalue().splitlines() if "error:" in line]
    return int(code or 0), " / ".join(lines) or err.getvalue().strip()


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", help="also write the table here")
    args = parser.parse_args()
    rows = ["| command | exit | what it prints |", "|---|---|---|"]
    with tempfile.TemporaryDirectory() as tmp:
        for k, (case, _) in enumerate(CASES):
            case_dir = Path(tmp) / str(k)
            case_dir.mkdir()
            files = _files(case_dir)
            code, line = run(case, files)
            line = line.replace(tmp, "TMP").replace("|", "\\|")
            rows.append(f"| `ridepsd {case}` | {code} | {line} |")
    text = "\n".join(rows) + "\n"
    print(text, end="")
    if args.out:
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
