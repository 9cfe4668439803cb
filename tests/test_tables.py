"""Tests of the studies' Markdown tables, which studies/tables.py prints: the tables the README and docs take from the
results files."""

import json
import os
import subprocess
import sys

import pytest

from cli import refused, refused_cli
from studies import halfcheetah, locomotion, navigation, sensitivity, tables
from studies.plumbing import runner

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def table_in(text, header):
    """The Markdown table of `text` whose header row starts with `header`."""
    lines = text[text.index(header):].splitlines()
    return "\n".join(lines[:next(i for i, line in enumerate(lines) if not line.startswith("|"))])


def fake_run(maze, algo, seed, sc, mi):
    return dict(maze=maze, algo=algo, seed=seed, total_timesteps=1000, state_coverage_repeats=[sc] * 3,
                mutual_information_repeats=[mi] * 3)


def navigation_report():
    runs = [fake_run("9RoomMaze", "rest", 1, 0.6, 1.4), fake_run("9RoomMaze", "rest", 2, 0.8, 1.6),
            fake_run("9RoomMaze", "diayn", 1, 0.3, 2.0), fake_run("9RoomMaze", "diayn", 2, 0.7, 2.2),
            fake_run("DoorMaze", "diayn", 1, 0.5, 2.1)]
    return dict(total_timesteps=1000, aggregates=navigation.aggregate(runs), runs=runs)


def test_navigation_table_has_algorithms_as_rows_mazes_in_the_paper_s_order_and_the_best_mean_in_bold():
    text = navigation.navigation_table(navigation_report(), "state_coverage")
    lines = text.splitlines()
    assert lines[0] == "| SC | DoorMaze | 9RoomMaze |"  # the paper's maze order, not the file's
    rest_row, diayn_row = lines[2].split(" | "), lines[3].split(" | ")
    assert rest_row[0] == "| ReST" and rest_row[1] == ""  # ReST did not run on DoorMaze: an empty cell
    low, high = navigation.aggregate([fake_run("9RoomMaze", "rest", s, v, 0) for s, v in ((1, 0.6), (2, 0.8))])[
        "9RoomMaze"]["rest"]["state_coverage"]["ci95"]
    assert rest_row[2] == f"**0.70** [{low:.2f}, {high:.2f}] |"  # 0.70 > DIAYN's 0.50
    assert diayn_row[1] == "**0.50** [0.50, 0.50] (1 seed)"  # fewer seeds than the other cells: said
    assert diayn_row[2].startswith("0.50 [") and "seed" not in diayn_row[2]
    mi = navigation.navigation_table(navigation_report(), "mutual_information").splitlines()
    assert mi[3].split(" | ")[2].startswith("**2.10**")  # in MI DIAYN is the best


def test_improvement_table_gives_the_share_of_seed_pairs_rest_wins():
    lines = navigation.improvement_table(navigation_report()).splitlines()
    assert lines[0] == "| P(ReST > it), SC / MI | DoorMaze | 9RoomMaze |"
    # SC: 0.6 > 0.3, 0.6 < 0.7, 0.8 > 0.3, 0.8 > 0.7 -> 3/4; MI: ReST lower in every pair -> 0
    assert lines[2] == "| DIAYN |  | 0.75 / 0.00 |"


def test_the_command_prints_the_file_s_tables_and_refuses_a_missing_file_in_one_line(tmp_path):
    path = tmp_path / "navigation.json"
    path.write_text(json.dumps(navigation_report()))
    command = [sys.executable, os.path.join(ROOT, "studies", "tables.py"), "navigation", "--file", str(path)]
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    assert "1,000 env steps, seeds [1, 2]" in out and "| SC | DoorMaze | 9RoomMaze |" in out
    assert "| MI (nats) | DoorMaze | 9RoomMaze |" in out
    missing = subprocess.run(command[:-1] + [str(tmp_path / "none.json")], capture_output=True, text=True)
    assert missing.returncode == 2 and len(missing.stderr.strip().splitlines()) == 1
    assert "none.json" in missing.stderr


def test_budget_table_puts_both_budgets_side_by_side_on_the_longer_study_s_seeds_only(tmp_path):
    """The 2M file has seeds 1 and 2 on 9RoomMaze; the 10M one seed 1 (ReST) and seeds 1-2 (DIAYN): each 2M cell is
    of the 10M cell's seeds alone, and a 2M cell missing one of them is left empty."""
    short = navigation_report()
    long_runs = [dict(fake_run("9RoomMaze", "rest", 1, 0.9, 2.2), total_timesteps=5000),
                 dict(fake_run("9RoomMaze", "diayn", 1, 0.4, 2.2), total_timesteps=5000),
                 dict(fake_run("9RoomMaze", "diayn", 2, 0.6, 2.2), total_timesteps=5000),
                 dict(fake_run("DoorMaze", "rest", 1, 0.5, 1.0), total_timesteps=5000)]
    long = dict(total_timesteps=5000, aggregates=navigation.aggregate(long_runs), runs=long_runs)
    lines = navigation.budget_table(long, short, "state_coverage").splitlines()
    assert lines[0] == "| SC | DoorMaze, 0.001M | DoorMaze, 0.005M | 9RoomMaze, 0.001M | 9RoomMaze, 0.005M |"
    rest_row, diayn_row = (line.split(" | ") for line in lines[2:])
    assert rest_row[1] == ""  # no ReST run of DoorMaze at the short budget
    assert rest_row[2] == "**0.50** [0.50, 0.50] (1 seed)"
    assert rest_row[3] == "**0.60** [0.60, 0.60] (1 seed)"  # seed 1's 0.6, not the mean with seed 2's 0.8
    assert rest_row[4] == "**0.90** [0.90, 0.90] (1 seed) |"
    assert diayn_row[3].startswith("0.50 [") and "seed" not in diayn_row[3]  # seeds 1-2: 0.3 and 0.7
    assert diayn_row[4].startswith("0.50 [")
    assert diayn_row[1] == diayn_row[2] == ""  # DIAYN has no DoorMaze run in the longer study: not shown
    path, other = tmp_path / "long.json", tmp_path / "short.json"
    path.write_text(json.dumps(long))
    other.write_text(json.dumps(short))
    command = [sys.executable, os.path.join(ROOT, "studies", "tables.py"), "navigation", "--file", str(path),
               "--against", str(other)]
    out = subprocess.run(command, capture_output=True, text=True, check=True).stdout
    assert "0.001M" in out.splitlines()[0] and "0.005M env steps, seeds [1, 2]" in out
    assert "| MI (nats) | DoorMaze, 0.001M |" in out
    missing = subprocess.run(command[:-1] + [str(tmp_path / "none.json")], capture_output=True, text=True)
    assert missing.returncode == 2 and missing.stderr.count("\n") == 1 and "--against" in missing.stderr


def test_locomotion_table_reads_the_shipped_results_file():
    """The shipped file's first summary is the paper's study, at rest.py's MuJoCo defaults; every setting in the
    file gets its own table (Ant-v5's study at 500,000 steps has x-y coverage)."""
    with open(os.path.join(ROOT, "results", "locomotion.json")) as f:
        report = json.load(f)
    first = report["summaries"][0]
    assert (first["total_timesteps"], first["rest_args"]) == (1_000_000, "")
    summary = first["summary"]
    lines = locomotion.locomotion_table(summary).splitlines()
    cells = sum(len(per_algo) for per_algo in summary.values())
    assert len(lines) == 2 + cells and "x-y coverage" not in lines[0]
    printed = locomotion.locomotion_tables(report)
    assert printed.startswith("1,000,000 env steps\n\n" + "\n".join(lines))
    assert printed.count("env steps\n\n| robot |") == len(report["summaries"])
    hopper = summary["Hopper-v4"]["rest"]
    row = next(line for line in lines if line.startswith("| Hopper-v4 | ReST |"))
    best = max(c["x_coverage"]["mean"] for c in summary["Hopper-v4"].values())
    mean = f"{hopper['x_coverage']['mean']:.1f}"
    assert f"{f'**{mean}**' if hopper['x_coverage']['mean'] == best else mean} [{hopper['x_coverage']['ci95'][0]:.1f}" \
        in row
    assert row.endswith(f"| {hopper['forward']} / {hopper['backward']} / {hopper['in_place']} | 3 |")


def test_the_readme_s_and_docs_navigation_tables_are_the_shipped_results_file_s():
    """The README's Figure 4 table and docs/results.md's SC, MI and probability tables hold the cells that
    `python studies/tables.py navigation` (and `--improvement`) prints from results/navigation.json (the first
    column's labels may be spelled out)."""
    with open(os.path.join(ROOT, "results", "navigation.json")) as f:
        report = json.load(f)

    def cells(table):  # the header and every row's cells but the label
        return [line.split(" | ")[1:] for line in table.strip().splitlines() if not line.startswith("|---")]

    sc, mi = (navigation.navigation_table(report, metric) for metric in ("state_coverage", "mutual_information"))
    improvement = navigation.improvement_table(report)
    with open(os.path.join(ROOT, "README.md")) as f:
        assert cells(table_in(f.read(), "| SC | DoorMaze")) == cells(sc)
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = f.read()
    assert cells(table_in(docs, "| SC | DoorMaze")) == cells(sc)
    assert cells(table_in(docs, "| MI (nats, max 2.30) | DoorMaze")) == cells(mi)
    assert cells(table_in(docs, "| P(ReST > it), SC / MI | DoorMaze")) == cells(improvement)


def test_halfcheetah_table_names_what_each_arm_changes_and_puts_its_controls_below_it(tmp_path):
    def summary(coverage, seeds=(1, 2)):
        stats = dict(per_seed=[coverage] * len(seeds), mean=coverage, ci95=[coverage - 1, coverage + 1])
        return dict(seeds=list(seeds), x_coverage=stats, mean_max_abs_x=dict(stats, mean=coverage / 4), forward=3,
                    backward=1, in_place=16)

    report = dict(summary={
        "alpha": dict(arms={"rest_alpha_100": summary(30.0)}, control_env="HalfCheetah-v4",
                      controls={"rest": summary(25.0), "diayn": summary(27.0)}),
        "budget": dict(arms={"diayn_3M": summary(40.0, seeds=(1,))}, control_env="HalfCheetah-v4",
                       controls={"diayn": summary(26.0, seeds=(1,))})})
    lines = halfcheetah.halfcheetah_table(report).splitlines()
    assert lines[0].startswith("| test | arm | robot | x coverage (cells) |")
    assert lines[2] == "| alpha | ReST --alpha 100 | HalfCheetah-v4 | 30.0 [29.0, 31.0] | 7.50 [29.00, 31.00] | " \
                       "3 / 1 / 16 | 1, 2 |"
    assert [line.split(" | ")[1] for line in lines[3:]] == ["control: ReST", "control: DIAYN",
                                                            "DIAYN, 3M env steps", "control: DIAYN"]
    assert lines[-1].endswith("| 1 |")
    path = tmp_path / "halfcheetah.json"
    path.write_text(json.dumps(report))
    out = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "tables.py"), "halfcheetah", "--file",
                          str(path)], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "\n".join(lines)


def test_sensitivity_tables_lay_each_grid_out_as_rows_by_columns_with_the_default_in_bold(tmp_path, monkeypatch):
    """Per maze and grid a table: rows the first setting, columns the second, each cell SC; MI with intervals, rest.py's
    maze default in bold, a cell of fewer seeds says so; below the maze, the claim's counts (ReST's cells above DIAYN's
    best cell's mean and its upper end)."""
    def run(algo, row, column, seed, sc):
        names = sensitivity.GRIDS[algo]
        return {"maze": "DoorMaze", "algo": algo, names[0]: row, names[1]: column, "seed": seed,
                "total_timesteps": 1000, "state_coverage_repeats": [sc] * 3, "mutual_information_repeats": [2 * sc] * 3,
                "training_code": "x"}

    runs = [run("rest", 1.0, 3.0, 1, 0.6), run("rest", 1.0, 3.0, 2, 0.8), run("rest", 3.0, 3.0, 1, 0.3),
            run("rest", 3.0, 3.0, 2, 0.5), run("diayn", 3e-3, 10, 1, 0.5), run("diayn", 3e-3, 10, 2, 0.5),
            run("diayn", 3e-3, 30, 1, 0.2)]
    args = sensitivity.Args(mazes=("DoorMaze",), alpha=(1.0, 3.0), rnd_frequency=(3.0, 10.0),
                            model_learning_rate=(3e-3,), model_steps=(10, 30), seeds=(1, 2), total_timesteps=1000)
    monkeypatch.chdir(tmp_path)
    report = sensitivity.report_of(runs, {}, args)
    parts = sensitivity.sensitivity_tables(report).split("\n\n")
    assert len(parts) == 3  # ReST's grid, DIAYN's grid, the claim
    rest_lines, diayn_lines = parts[0].splitlines(), parts[1].splitlines()
    assert rest_lines[0] == "| DoorMaze, ReST: SC; MI (nats) | rnd_frequency 3 | rnd_frequency 10 |"
    low, high = report["cells"]["DoorMaze"]["rest"][0]["state_coverage"]["ci95"]
    assert rest_lines[2].startswith(f"| alpha 1 | **0.70 [{low:.2f}, {high:.2f}]; 1.40 [")  # the default: bold
    assert rest_lines[2].endswith("|  |") and rest_lines[3].startswith("| alpha 3 | 0.40 [")  # no run: empty cell
    assert diayn_lines[2] == "| model_learning_rate 0.003 | **0.50 [0.50, 0.50]; 1.00 [1.00, 1.00]** | " \
                             "0.20 [0.20, 0.20]; 0.40 [0.40, 0.40] (1 seed) |"
    # DIAYN's best is 0.50 [0.50, 0.50]: ReST's 0.70 is above its mean and upper end, 0.40 neither
    assert parts[2] == "DoorMaze: DIAYN's best cell (model_learning_rate 0.003, model_steps 10) has SC 0.50 " \
                       "[0.50, 0.50]; ReST's cells above its mean: 1 of 2, above its upper end: 1 of 2."


def test_the_docs_halfcheetah_table_is_the_shipped_results_file_s():
    """docs/results.md's table of the HalfCheetah tests is what `python studies/tables.py halfcheetah` prints from
    results/halfcheetah.json, row for row."""
    with open(os.path.join(ROOT, "results", "halfcheetah.json")) as f:
        printed = halfcheetah.halfcheetah_table(json.load(f))
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = f.read()
    assert table_in(docs, printed.splitlines()[0]) == printed


def test_the_docs_sensitivity_tables_are_the_shipped_results_file_s():
    """docs/results.md's grids and claim lines of the sensitivity study are what `python studies/tables.py
    sensitivity` prints from results/sensitivity.json."""
    with open(os.path.join(ROOT, "results", "sensitivity.json")) as f:
        parts = sensitivity.sensitivity_tables(json.load(f)).split("\n\n")
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = f.read()
    for part in parts:
        if part.startswith("|"):  # a grid: the docs' table under the same header, row for row
            assert table_in(docs, part.splitlines()[0]) == part
        else:  # a maze's claim line, as printed (the docs may wrap it)
            assert part in " ".join(docs.split())
    assert sum(part.startswith("|") for part in parts) == 4  # 2 mazes x 2 grids


def test_the_sensitivity_default_cells_are_the_navigation_study_s_runs_bit_for_bit():
    """What docs/results.md says of the grids' default cells: each run at rest.py's maze defaults has exactly the SC
    and MI repeats of the navigation study's run of its maze, algorithm and seed (the same command on the same
    training code, trained twice)."""
    with open(os.path.join(ROOT, "results", "sensitivity.json")) as f:
        grid = json.load(f)
    with open(os.path.join(ROOT, "results", "navigation.json")) as f:
        study = {(r["maze"], r["algo"], r["seed"]): r for r in json.load(f)["runs"]
                 if r["total_timesteps"] == grid["total_timesteps"] and not r.get("rest_args")}
    defaults = [r for r in grid["runs"] if all(r[grid["grids"][r["algo"]][axis]] ==
                                               sensitivity.rest.PRESETS["maze"][grid["grids"][r["algo"]][axis]]
                                               for axis in ("rows", "columns"))]
    assert len(defaults) == 2 * 2 * len(grid["seeds"])  # 2 mazes x 2 algorithms x the seeds
    for run in defaults:
        twin = study[run["maze"], run["algo"], run["seed"]]
        for metric in ("state_coverage_repeats", "mutual_information_repeats"):
            assert run[metric] == twin[metric], (run["run_dir"], metric)
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = " ".join(f.read().split())
    assert "their per-seed SC and MI equal `results/navigation.json`'s seeds 1-3 exactly" in docs


def test_the_docs_10m_tables_are_the_shipped_results_files():
    """docs/results.md's 5x budget tables are what `python studies/tables.py navigation --file
    results/navigation_10M.json --against results/navigation.json` (and `--improvement`) prints, row for row."""
    with open(os.path.join(ROOT, "results", "navigation_10M.json")) as f:
        long = json.load(f)
    with open(os.path.join(ROOT, "results", "navigation.json")) as f:
        short = json.load(f)
    printed = [navigation.budget_table(long, short, metric) for metric in ("state_coverage", "mutual_information")]
    printed.append(navigation.improvement_table(long))
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = f.read()
    for table in printed:
        assert table_in(docs, table.splitlines()[0]) == table
    assert printed[0].splitlines()[0] == "| SC | DoorMaze, 2M | DoorMaze, 10M | 9RoomMaze, 2M | 9RoomMaze, 10M |"


def test_the_authors_rnd_table_puts_their_rest_beside_ours_and_diayn_on_its_own_seeds(tmp_path):
    """`tables.py navigation --file <the authors' RND study> --against <navigation study>`: per maze, ReST with the
    authors' RND, ReST with ours and DIAYN, each over the authors' study's seeds alone (9RoomMaze: seed 1, so ours is
    0.6, not the mean with seed 2); a maze whose other cells lack one of its seeds shows only its own."""
    ours = navigation_report()
    runs = [dict(fake_run("9RoomMaze", "rest", 1, 0.2, 1.0), rest_args=navigation.AUTHORS_RND),
            dict(fake_run("DoorMaze", "rest", 1, 0.4, 1.1), rest_args=navigation.AUTHORS_RND)]
    authors = dict(total_timesteps=1000, aggregates=navigation.aggregate(runs), runs=runs,
                   rest_args=navigation.AUTHORS_RND)
    lines = navigation.rnd_table(authors, ours, "state_coverage").splitlines()
    assert lines[0] == "| SC | DoorMaze | 9RoomMaze |"
    rows = {line.split(" | ")[0]: line.split(" | ")[1:] for line in lines[2:]}
    assert rows["| ReST, the authors' RND"] == ["0.40 [0.40, 0.40]", "0.20 [0.20, 0.20] |"]
    assert rows["| ReST, ours"] == ["", "**0.60** [0.60, 0.60] |"]  # no DoorMaze ReST run of ours
    assert rows["| DIAYN"] == ["**0.50** [0.50, 0.50]", "0.30 [0.30, 0.30] |"]  # the best of its column
    path, other = tmp_path / "authors.json", tmp_path / "ours.json"
    path.write_text(json.dumps(authors))
    other.write_text(json.dumps(ours))
    out = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "tables.py"), "navigation", "--file",
                          str(path), "--against", str(other)], capture_output=True, text=True, check=True).stdout
    assert "| SC | DoorMaze | 9RoomMaze |" in out and "| MI (nats) | DoorMaze | 9RoomMaze |" in out
    assert "ReST, the authors' RND" in out and f"ours: {other}" in out


def test_changes_sets_every_mean_over_seeds_of_a_results_file_beside_an_older_one_s(tmp_path):
    """`tables.py changes --file NEW --against OLD`: a row per mean both files have (aggregates, summaries, grids),
    with the difference; the entries and the curves are not summaries; a missing flag is one line and exit 2."""
    older = navigation_report()
    runs = [fake_run("9RoomMaze", "rest", 1, 0.5, 1.4), fake_run("9RoomMaze", "rest", 2, 0.9, 1.6),
            fake_run("9RoomMaze", "diayn", 1, 0.3, 2.0), fake_run("DoorMaze", "rest", 1, 0.4, 1.0)]
    newer = dict(total_timesteps=1000, aggregates=navigation.aggregate(runs), runs=runs,
                 curves={"9RoomMaze": {"rest": {"state_coverage": [dict(mean=0.1, ci95=[0.0, 0.2])]}}})
    lines = tables.changes(newer, older).splitlines()
    assert lines[0] == "| mean over seeds | before | after | after - before |"
    rows = {line.split(" | ")[0][2:]: line.split(" | ")[1:] for line in lines[2:]}
    assert rows["aggregates / 9RoomMaze / rest / state_coverage"] == ["0.700", "0.700", "+0.000 |"]
    assert rows["aggregates / 9RoomMaze / diayn / state_coverage"] == ["0.500", "0.300", "-0.200 |"]
    assert rows["aggregates / 9RoomMaze / diayn / mutual_information"] == ["2.100", "2.000", "-0.100 |"]
    assert len(rows) == 4  # DoorMaze's ReST is new (no older mean) and DIAYN's DoorMaze is gone: no row
    assert not any(path.startswith(("runs", "curves")) for path in rows)
    path, other = tmp_path / "new.json", tmp_path / "old.json"
    path.write_text(json.dumps(newer))
    other.write_text(json.dumps(older))
    command = [sys.executable, os.path.join(ROOT, "studies", "tables.py"), "changes", "--file", str(path)]
    out = subprocess.run([*command, "--against", str(other)], capture_output=True, text=True, check=True).stdout
    assert out.strip() == tables.changes(newer, older)
    alone = subprocess.run(command, capture_output=True, text=True)
    assert alone.returncode == 2 and len(alone.stderr.strip().splitlines()) == 1 and "--against" in alone.stderr


def test_networks_table_gives_the_share_of_seed_pairs_a_network_per_skill_wins():
    runs = [fake_run("CenterMaze", "dads", 1, 0.4, 1.2), fake_run("CenterMaze", "dads", 2, 0.5, 1.3),
            fake_run("CenterMaze", "dads-i", 1, 0.9, 1.0), fake_run("CenterMaze", "dads-i", 2, 0.45, 1.4),
            fake_run("CenterMaze", "diayn", 1, 0.5, 2.0)]
    lines = navigation.networks_table(dict(aggregates=navigation.aggregate(runs))).splitlines()
    assert lines[0] == "| P(one network per skill > one for all), SC / MI | CenterMaze |"
    assert lines[2] == "| DIAYN-i against DIAYN |  |"  # no DIAYN-i run: nothing to compare
    # SC: 0.9 beats both, 0.45 beats 0.4 only -> 3/4; MI: 1.0 beats neither, 1.4 beats both -> 2/4
    assert lines[3] == "| DADS-i against DADS | 0.75 / 0.50 |"


def test_the_docs_networks_table_and_its_numbers_are_the_shipped_results_file_s():
    """docs/results.md's table of a network per skill against one for all is what `python studies/tables.py navigation
    --networks` prints from results/navigation.json, and the SC means its text quotes are the file's."""
    with open(os.path.join(ROOT, "results", "navigation.json")) as f:
        report = json.load(f)
    printed = navigation.networks_table(report)
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        text = f.read()
    assert table_in(text, printed.splitlines()[0]) == printed
    docs = " ".join(text.split())
    sc = {m: {a: f"{c['state_coverage']['mean']:.2f}" for a, c in per.items()} for m, per in report["aggregates"].items()}
    for maze in ("CenterMaze", "4RoomMaze"):
        assert f"{sc[maze]['dads-i']} against {sc[maze]['dads']} on {maze}" in docs


def test_the_docs_figure5_tables_are_the_shipped_results_file_s():
    """docs/results.md's tables of what the shipped skills do are what `python studies/tables.py figure5` prints from
    results/figure5.json, row for row, one per robot."""
    from studies import figure5
    with open(os.path.join(ROOT, "results", "figure5.json")) as f:
        printed = figure5.printed_tables(json.load(f)).split("\n\n")
    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        docs = f.read()
    assert len(printed) == 3
    for table in printed:
        assert table_in(docs, table.splitlines()[0]) == table


def test_the_command_prints_the_networks_and_figure5_tables_from_the_shipped_files():
    script = os.path.join(ROOT, "studies", "tables.py")
    networks = subprocess.run([sys.executable, script, "navigation", "--networks"], cwd=ROOT, capture_output=True,
                              text=True, check=True).stdout
    assert networks.startswith("| P(one network per skill > one for all), SC / MI | DoorMaze |")
    behaviours = subprocess.run([sys.executable, script, "figure5"], cwd=ROOT, capture_output=True, text=True,
                                check=True).stdout
    assert [line.split(" | ")[0] for line in behaviours.splitlines() if line.startswith("| ") and " | ReST |" in line] \
        == ["| Hopper-v4", "| HalfCheetah-v4", "| Walker2d-v4"]


def test_the_docs_table_of_what_re_making_changed_is_the_files_it_compares():
    """docs/results.md's before/after table: its 'after' numbers are the shipped results files', its 'before' those of
    the files they replaced (commit 29c7389's, read from the checkout's history)."""
    def shipped(name, commit=None):
        if commit is None:
            with open(os.path.join(ROOT, "results", name)) as f:
                return json.load(f)
        shown = subprocess.run(["git", "show", f"{commit}:results/{name}"], cwd=ROOT, capture_output=True, text=True)
        if shown.returncode != 0:
            pytest.skip(f"this checkout has no history of results/{name} (git show: {shown.stderr.strip()})")
        return json.loads(shown.stdout)

    with open(os.path.join(ROOT, "docs", "results.md")) as f:
        rows = {line.split(" | ")[0].strip("| "): line.split(" | ")[1:]
                for line in table_in(f.read(), "| results file | before | after |").splitlines()[2:]}
    assert shipped("tabular_study.json")["families"] == shipped("tabular_study.json", "29c7389")["families"]
    assert rows["tabular_study.json"][1] == "identical"
    for column, commit in ((1, None), (0, "29c7389")):
        speeds = shipped("skills_sps.json", commit)["speeds"]
        ratios = {label: f"{speeds[algo]['50']['ratio_to_reference']:.2f}"
                  for algo, label in (("rest", "ReST"), ("diayn", "DIAYN"), ("diayn-i", "DIAYN-i"))}
        shown = ", ".join(f"{label} {ratio}" for label, ratio in ratios.items())
        assert rows["skills_sps.json"][column].endswith(shown)
    assert runner.trained_by_this_code(shipped("skills_sps.json")["training_code"])
    def means(row, tables, metric, labels):
        """The row's after and before cells end with each algorithm's means over seeds of `metric`, one per table of
        tables(commit), written as the docs write them: "ReST 0.55 / 0.65, DIAYN ..."."""
        for column, commit in ((1, None), (0, "29c7389")):
            found = tables(commit)
            shown = ", ".join(f"{label} " + " / ".join(f"{table[algo][metric]['mean']:.2f}" for table in found)
                              for algo, label in labels)
            assert rows[row][column].endswith(shown), (row, commit)

    mazes = ("DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze")
    means("navigation.json", lambda commit: [shipped("navigation.json", commit)["aggregates"][m] for m in mazes],
          "state_coverage", (("rest", "ReST"), ("diayn", "DIAYN")))
    assert all(runner.trained_by_this_code(code) for code in shipped("navigation.json")["training_code_versions"])
    downstream = [f"downstream_{maze}.json" for maze in ("9RoomMaze", "4RoomMaze")]
    means(", ".join(downstream), lambda commit: [shipped(name, commit)["aggregates"] for name in downstream],
          "success", (("rest", "ReST"), ("diayn", "DIAYN"), ("flat", "flat PPO")))
    assert all(runner.trained_by_this_code(code, ("studies/downstream.py",))
               for name in downstream for code in shipped(name)["training_code_versions"])

    grid_mazes = ("DoorMaze", "9RoomMaze")
    for column, commit in ((1, None), (0, "29c7389")):
        study = shipped("sensitivity.json", commit)
        claim, cell = study["claim"], rows["sensitivity.json"][column]
        counts = " / ".join(f"{round(claim[m]['share_above_upper'] * claim[m]['rest_cells'])} of "
                            f"{claim[m]['rest_cells']}" for m in grid_mazes)
        assert counts in cell, (commit, counts)
        best = [claim[m]["diayn_best"]["state_coverage"] for m in grid_mazes]
        shown = [f"{b['mean']:.2f} [{b['ci95'][0]:.2f}, {b['ci95'][1]:.2f}]" for b in best]
        assert cell.index(shown[0]) < cell.index(shown[1]), (commit, shown)
        rest_best = [max(c["state_coverage"]["mean"] for c in study["cells"][m]["rest"]) for m in grid_mazes]
        assert f"ReST's best {rest_best[0]:.2f} / {rest_best[1]:.2f}" in cell, (commit, rest_best)
    assert all(runner.trained_by_this_code(code) for code in shipped("sensitivity.json")["training_code_versions"])


@pytest.mark.parametrize("study, content, named", [
    ("navigation", "[1]", "is not a results file (not a JSON object)"),
    ("navigation", '{"a": 1}', "is not a navigation results file (KeyError: 'runs')"),
    ("locomotion", '{"a": 1}', "is not a locomotion results file"),
    ("sensitivity", '{"a": 1}', "is not a sensitivity results file"),
    ("figure5", '{"a": 1}', "is not a figure5 results file"),
    ("navigation", "[" * 100_000, "nested too deeply"),
    ("navigation", None, "not a regular file"),
], ids=["a list", "another file", "locomotion", "sensitivity", "figure5", "nested", "a FIFO"])
def test_a_file_that_is_not_the_study_s_results_file_is_refused_in_one_line(tmp_path, study, content, named):
    path = tmp_path / "file.json"
    os.mkfifo(path) if content is None else path.write_text(content)
    done = subprocess.run([sys.executable, os.path.join(ROOT, "studies", "tables.py"), study, "--file", str(path)],
                          capture_output=True, text=True, timeout=60)
    assert named in refused_cli(done)


def test_changes_skips_a_mean_that_is_no_number_and_refuses_a_file_nested_too_deeply(tmp_path, capsys):
    """`tables.py changes` of files that are not results files: a "mean" that is not a number is no mean over seeds
    (no row, no traceback); JSON nested deeper than Python's recursion is refused in one line."""
    odd = tmp_path / "odd.json"
    odd.write_text(json.dumps({"a": {"mean": "abc", "ci95": 0}, "b": {"mean": None, "ci95": 0},
                               "c": {"mean": 0.5, "ci95": [0.4, 0.6]}}))
    tables.main(tables.Args(study="changes", file=str(odd), against=str(odd)))
    assert capsys.readouterr().out.splitlines()[2:] == ["| c | 0.500 | 0.500 | +0.000 |"]
    deep = tmp_path / "deep.json"
    deep.write_text('{"a": ' * 900 + "1" + "}" * 900)
    line = refused(capsys, tables.main, tables.Args(study="changes", file=str(deep), against=str(odd)))
    assert line == f"tables.py: error: {str(deep)!r} or {str(odd)!r} is not a results file (nested too deeply)"
