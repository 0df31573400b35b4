"""``python -m soppi_gym.report DIR``: write ``DIR/report.md`` and its figures from the runs under DIR.

Reads every ``result.json`` below DIR (a record that is partial, corrupt or breaks the schema is skipped,
named on stderr with its field, and listed in the report; a duplicate of a row's seed is counted once),
tabulates mean ± std per setting (with each row's configured episode length: runs of different lengths are
separate rows, runs the env ended early are counted), what each row's controller costs (training env steps
and seconds, model steps and milliseconds per control step), one-tailed Welch (and paired-seed) t-tests for
the comparisons the experiment config lists (default: SOPPI vs each other planner at equal K, and SOPPI at its
smallest K vs the others at their largest), and draws the figures.
"""

from __future__ import annotations

import argparse
import sys

from soppi_gym.experiments.report import load_runs, write_report

__all__ = ["main"]


def main(argv: list[str] | None = None) -> int:
    """Command-line entry point; returns the exit status."""
    parser = argparse.ArgumentParser(prog="python -m soppi_gym.report", description=__doc__.splitlines()[0])
    parser.add_argument("root", help="a sweep folder (e.g. multirun/paper_cartpole)")
    parser.add_argument("--compare", nargs=2, action="append", metavar=("ROW", "BASELINE"),
                        help="a comparison by row labels (repeatable); default: the experiment's list")
    parser.add_argument("--equal-k", action="store_true",
                        help="default comparisons at equal K only (no smallest-K SOPPI vs largest-K others)")
    parser.add_argument("--no-figures", action="store_true", help="only the markdown tables")
    parser.add_argument("--out", help="write report.md and the figures here (default: ROOT)")
    args = parser.parse_args(argv)
    try:
        comparisons = args.compare or ("equal_k" if args.equal_k else None)
        path = write_report(args.root, comparisons=comparisons, figures=not args.no_figures, out_dir=args.out,
                            strict=bool(args.compare))
    except ValueError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    for problem in load_runs(args.root)[1]:
        print(f"skipped {problem}", file=sys.stderr)
    print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
