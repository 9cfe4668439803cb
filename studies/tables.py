"""The README's and docs' result tables, in Markdown, from the studies' results files alone (no run folders): what
a fresh clone prints is what the docs show. Each study owns its tables (and prints them at its end); this prints them
from a results file.

    python studies/tables.py navigation                       # Figure 4: SC and MI with 95% intervals over seeds
    python studies/tables.py navigation --improvement         # ReST's probability of improvement, per maze
    python studies/tables.py navigation --networks            # a network per skill against one for all (DIAYN, DADS)
    python studies/tables.py navigation --file results/navigation_10M.json
    python studies/tables.py navigation --file results/navigation_10M.json --against results/navigation.json
                                                              # both budgets side by side, on the same seeds
    python studies/tables.py navigation --file results/navigation_authors_rnd.json --against results/navigation.json
                                                              # ReST with the authors' RND beside ours and DIAYN
    python studies/tables.py locomotion                       # Figure 6: x coverage and mean max |x| per robot,
                                                              # a table per budget and rest.py flags in the file
    python studies/tables.py halfcheetah                      # the HalfCheetah tests: every arm beside its controls
    python studies/tables.py sensitivity                      # ReST's and DIAYN's 3 x 3 grids per maze, and the claim
    python studies/tables.py figure5                          # what every shipped skill's rollouts do, per robot
    python studies/tables.py changes --file results/navigation.json --against OLD.json
                                                              # every mean of a results file beside an older one's

A cell is the mean over seeds with its 95% percentile-bootstrap interval (studies/plumbing/stats.py); bold marks the
highest mean of a column; a cell of fewer seeds than the most in its table says how many it has.
"""

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, Optional

import tyro

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from studies import figure5, halfcheetah, locomotion, navigation, sensitivity  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.stats import markdown  # noqa: E402


@dataclass
class Args:
    study: tyro.conf.Positional[Literal["navigation", "locomotion", "halfcheetah", "sensitivity", "figure5", "changes"]]
    """which results file's table: navigation, locomotion, halfcheetah, sensitivity or figure5
    (results/<study>.json); changes: every mean over seeds of --file beside the same one in --against (the same
    study, another version of it)"""
    file: Optional[str] = None
    """another results file of the same study (e.g. results/navigation_10M.json)"""
    improvement: bool = False
    """navigation: ReST's probability of improvement over each algorithm (share of seed pairs it wins) instead"""
    networks: bool = False
    """navigation: the probability that a network per skill beats one for all (DIAYN-i against DIAYN, DADS-i against
    DADS) instead"""
    against: Optional[str] = None
    """navigation: a results file of another budget (e.g. results/navigation.json), shown beside --file's on --file's
    seeds"""


def read(path, flag):
    """A results file's report, or one line naming the bad file and exit status 2."""
    try:
        report = runner.load_json(path)
    except (OSError, ValueError) as error:
        runner.refuse(f"tables.py: error: {flag} {path!r}: {error}")
    if not isinstance(report, dict):
        runner.refuse(f"tables.py: error: {flag} {path!r} is not a results file (not a JSON object)")
    return report


def means(report, path=()):
    """Every mean over seeds in a report (its summaries: a dict with `mean` and `ci95`), by its path of keys; not of
    the entries (`runs`) or the curves against env steps."""
    if isinstance(report, dict) and "mean" in report and "ci95" in report:
        number = isinstance(report["mean"], (int, float)) and not isinstance(report["mean"], bool)
        return {path: report["mean"]} if number else {}
    children = report.items() if isinstance(report, dict) else enumerate(report) if isinstance(report, list) else ()
    return {found: mean for key, child in children if key not in ("runs", "curves")
            for found, mean in means(child, (*path, key)).items()}


def changes(report, older):
    """A row per mean of `report` that `older` also has: its path, the older value, this one, the difference."""
    before = means(older)
    rows = [[" / ".join(map(str, path)), f"{before[path]:.3f}", f"{mean:.3f}",
             f"{round(mean - before[path], 3) + 0.0:+.3f}"] for path, mean in means(report).items() if path in before]
    return markdown(["mean over seeds", "before", "after", "after - before"], rows)


def main(args):
    if args.study == "changes":
        if not (args.file and args.against):
            runner.refuse("tables.py: error: changes needs --file (the new results file) and --against (the older one)")
        report, older = read(args.file, "--file"), read(args.against, "--against")
        try:
            print(changes(report, older))
        except RecursionError:  # JSON nested deeper than any results file
            runner.refuse(f"tables.py: error: {args.file!r} or {args.against!r} is not a results file (nested too "
                          "deeply)")
        return
    path = args.file or f"results/{args.study}.json"
    report = read(path, "--file")
    try:
        if args.study == "navigation":
            other = read(args.against, "--against") if args.against and not args.improvement else None
            print(navigation.printed_tables(report, args.improvement, other, args.against, args.networks))
        else:
            print(dict(locomotion=locomotion.locomotion_tables, halfcheetah=halfcheetah.halfcheetah_table,
                       sensitivity=sensitivity.printed_tables, figure5=figure5.printed_tables)[args.study](report))
    except (KeyError, TypeError, IndexError, AttributeError, ValueError) as error:  # another study's file, or none
        runner.refuse(f"tables.py: error: {path!r} is not a {args.study} results file ({type(error).__name__}: "
                      f"{error})")


if __name__ == "__main__":
    main(runner.cli(Args))
