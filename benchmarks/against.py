"""A benchmark before and after a change, in one run: this tree against a git revision.

Checks ``REV`` out into a temporary worktree and runs this tree's benchmark script on the code of
both trees (each first on ``PYTHONPATH``), ``--runs`` times each, taking turns so that the
machine's noise falls on both, with the same Python: before then after, then after then
before (a machine that speeds up or slows down over the runs favours neither side). Every figure
the script prints (a label followed by a number and a unit: ``p99 3.14 ms``) is collected; the
table gives the median of each before and after, and the median of the ratios of the runs
made side by side, with their quartiles: how far one pair of runs can be trusted (this machine's
noise moved identical trees' figures by 10 % over five runs). Run:
``python benchmarks/against.py HEAD~1 benchmarks/tick.py``. ``--before-python`` runs the before
side on another interpreter: ``--before-python OTHER/bin/python HEAD SCRIPT`` compares the two
interpreters on this tree's code (a venv for it: ``make setup PYTHON=... VENV=OTHER``).
"""

from __future__ import annotations

import argparse
import os
import re
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
FIGURE = re.compile(r"([A-Za-z_][\w/-]*)[ :=]+(-?\d+(?:\.\d+)?) ?(ms|us|s|%|x)(?!\w)")


def figures(output: str) -> dict[str, float]:
    """Each ``label number unit`` in ``output``, keyed by line number, subject and label: the
    subject is the line's first column (up to two spaces, as ``stages.py``'s stage names) when
    that holds no figure, else its first word."""
    found: dict[str, float] = {}
    for line_number, line in enumerate(output.splitlines()):
        head = re.split(r"\s{2,}", line.strip())[0]
        subject = head if not FIGURE.search(head) else head.split(maxsplit=1)[0].rstrip(":,")
        for label, value, unit in FIGURE.findall(line):
            found[f"{line_number}:{subject} {label} [{unit}]"] = float(value)
    return found


def run(tree: Path, script: str, args: list[str], python: str) -> dict[str, float]:
    env = {**os.environ, "PYTHONPATH": str(tree)}
    done = subprocess.run(
        [python, str(ROOT / script), *args],
        cwd=tree,
        env=env,
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{script} failed in {tree}:\n{done.stderr.strip()}")
    return figures(done.stdout)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("rev", help="the revision to compare against, e.g. HEAD~1 or main")
    parser.add_argument("script", help="the benchmark, relative to the repository")
    parser.add_argument("args", nargs=argparse.REMAINDER, help="passed to the benchmark")
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument(
        "--before-python", default=sys.executable, metavar="PATH", help="the before side's Python"
    )
    options = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="against-") as scratch:
        before_tree = Path(scratch) / "before"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", str(before_tree), options.rev],
            check=True,
            capture_output=True,
        )
        try:
            before: list[dict[str, float]] = []
            after: list[dict[str, float]] = []
            sides = [(before, before_tree, options.before_python), (after, ROOT, sys.executable)]
            for k in range(options.runs):
                print(f"run {k + 1} of {options.runs}", file=sys.stderr, flush=True)
                for results, tree, python in sides if k % 2 == 0 else sides[::-1]:
                    results.append(run(tree, options.script, options.args, python))
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(before_tree)],
                check=True,
                capture_output=True,
            )
    print(
        f"{options.script} {' '.join(options.args)}: {options.rev} on {options.before_python} "
        f"against this tree on {sys.executable}, median of {options.runs} runs each, taking turns"
    )
    width = max([40, *(len(key.split(":", 1)[1]) for key in after[0])])
    heads = f"{'before':>10} {'after':>10} {'after/before':>13} {'quartiles':>11}"
    print(f"{'figure':<{width}} {heads}")
    for key in after[0]:
        if not all(key in r for r in before + after):
            continue
        b = statistics.median(r[key] for r in before)
        a = statistics.median(r[key] for r in after)
        pairs = [y[key] / x[key] for x, y in zip(before, after, strict=True) if x[key]]
        ratio, spread = "-", ""
        if pairs:
            ratio = f"{statistics.median(pairs):.2f}"
            low, _, high = statistics.quantiles(pairs, n=4) if len(pairs) > 1 else pairs * 3
            spread = f"{low:.2f}-{high:.2f}"
        print(f"{key.split(':', 1)[1]:<{width}} {b:>10.3g} {a:>10.3g} {ratio:>13} {spread:>11}")


if __name__ == "__main__":
    main()
