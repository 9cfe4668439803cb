"""The README's and docs' result tables, in Markdown, from the studies' results files alone (no run folders): what
a fresh clone prints is what the docs show. Each study owns its tables (and prints them at its end); this prints them
from a results file.

    python studies/tables.py navigation                       # Figure 4: SC and MI with 95% intervals over seeds
    python studies/tables.py navigation --improvement         # ReST's probability of improvement, per maze
    python studies/tables.py navigation --file results/navigation_10M.json
    python studies/tables.py navigation --file results/navigation_10M.json --against results/navigation.json
                                                              # both budgets side by side, on the same seeds
    python studies/tables.py navigation --file results/navigation_authors_rnd.json --against results/navigation.json
                                                              # ReST with the authors' RND beside ours and DIAYN
    python studies/tables.py locomotion                       # Figure 6: x coverage and mean max |x| per robot,
                                                              # a table per budget and rest.py flags in the file
    python studies/tables.py halfcheetah                      # the HalfCheetah tests: every arm beside its controls
    python studies/tables.py sensitivity                      # ReST's and DIAYN's 3 x 3 grids per maze, and the claim

A cell is the mean over seeds with its 95% percentile-bootstrap interval (studies/plumbing/stats.py); bold marks the
highest mean of a column; a cell of fewer seeds than the most in its table says how many it has.
"""

import json
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from studies import halfcheetah, locomotion, navigation, sensitivity  # noqa: E402


@dataclass
class Args:
    study: tyro.conf.Positional[Literal["navigation", "locomotion", "halfcheetah", "sensitivity"]]
    """which results file's table: navigation, locomotion, halfcheetah or sensitivity (results/<study>.json)"""
    file: Optional[str] = None
    """another results file of the same study (e.g. results/navigation_10M.json)"""
    improvement: bool = False
    """navigation: ReST's probability of improvement over each algorithm (share of seed pairs it wins) instead"""
    against: Optional[str] = None
    """navigation: a results file of another budget (e.g. results/navigation.json), shown beside --file's on --file's
    seeds"""


def read(path, flag):
    """A results file's report, or one line naming the bad file and exit status 2."""
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError) as error:
        print(f"tables.py: error: {flag} {path!r}: {error}", file=sys.stderr)
        sys.exit(2)


def main(args):
    report = read(args.file or f"results/{args.study}.json", "--file")
    if args.study == "navigation":
        other = read(args.against, "--against") if args.against and not args.improvement else None
        print(navigation.printed_tables(report, args.improvement, other, args.against))
    else:
        print(dict(locomotion=locomotion.locomotion_tables, halfcheetah=halfcheetah.halfcheetah_table,
                   sensitivity=sensitivity.printed_tables)[args.study](report))


if __name__ == "__main__":
    main(tyro.cli(Args))
