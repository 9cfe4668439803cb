"""The front page: `make run` works every time it is typed, README.md is short and in a newcomer's order, and its
claims table holds the results files' numbers."""

import json
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SECTIONS = ("## Install", "## Quick start", "## Where to start reading", "## From the paper to the code",
            "## What was reproduced", "## Citation", "## Licence")
NUMBER = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?%?(?!\w)")  # 0.62, 2,039, 73%; not the 9 of 9RoomMaze


def read(*path):
    with open(os.path.join(ROOT, *path)) as f:
        return f.read()


def results(name):
    return json.loads(read("results", name))


def test_make_run_typed_twice_succeeds_both_times_each_in_a_new_run_folder(tmp_path):
    """The main job works every time it is typed, and says at its end where its results are and what they mean."""
    venv = sys.prefix  # the suite's own environment: the test must not create or update one
    command = ["make", "-C", ROOT, "run", f"VENV={venv}", f"RUNS={tmp_path}", "-o", f"{venv}/.installed",
               "ARGS=--total-timesteps 9600 --num-skills 2 --eval-rollouts 2"]
    # as typed at a shell, not as a sub-make of `make test` (whose flags and variables make passes down)
    environment = {key: value for key, value in os.environ.items() if key not in ("MAKEFLAGS", "MFLAGS", "MAKELEVEL")}
    for n in (1, 2):
        done = subprocess.run(command, capture_output=True, text=True, timeout=600, env=environment)
        assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-2000:]
        run = tmp_path / f"make-run-{n}"
        result = json.loads((run / "eval.json").read_text())
        assert result["env_steps"] == 9600
        assert f"results in {run}/" in done.stdout
        assert f"SC {result['state_coverage']:.2f}: the skills visit" in done.stdout
        assert "The navigation study's ReST on DoorMaze" in done.stdout
    assert sorted(os.listdir(tmp_path)) == ["make-run-1", "make-run-2"]


def test_readme_is_at_most_150_lines_with_the_newcomer_s_sections_in_order():
    text = read("README.md")
    assert len(text.splitlines()) <= 150
    positions = [text.index(f"\n{section}\n") for section in SECTIONS]
    assert positions == sorted(positions)
    spelled_out = {"RND": "random network distillation](https://arxiv.org/abs/1810.12894) (RND",
                   "DIAYN": "DIAYN](https://arxiv.org/abs/1802.06070) (Diversity Is All You Need",
                   "DADS": "DADS](https://arxiv.org/abs/1907.01657) (Dynamics-Aware Discovery of Skills",
                   "SC": "(SC, the share", "MI": "(MI, between"}
    prose = " ".join(text[:positions[0]].split())  # before Install, line breaks as spaces
    for name, words in spelled_out.items():  # spelled out, with its paper, where first used
        assert prose.find(words) + words.index(name) == prose.index(name), name


def test_front_page_and_docs_speak_to_users_not_of_requests_or_progress():
    # request numbers, progress-log phrases, one machine's facts (\s+: this file does not match them itself)
    banned = re.compile(r"issue\s+[0-9]|runs\s+so\s+far|as\s+they\s+finish|previous\s+rest\.py|this\s+machine's\s+disk"
                        r"|no\s+interval\s+yet|finished\s+so\s+far", re.IGNORECASE)
    for path in ("README.md", "Makefile", os.path.join("docs", "results.md"),
                 os.path.join("docs", "implementation_details.md"), os.path.join("docs", "tensorboard.md")):
        assert not banned.findall(read(path)), path


def claims():
    """The README's claims table: {first cell: the number cell}."""
    text = read("README.md")
    lines = text[text.index("| claim | here | the number | section |"):].splitlines()[2:]
    rows = [line.split(" | ") for line in lines[:next(i for i, line in enumerate(lines) if not line.startswith("|"))]]
    return {row[0].lstrip("| "): row[2] for row in rows}


def cell(stats, digits=2):
    """A mean with its 95% interval, as the docs' tables write it."""
    low, high = stats["ci95"]
    if digits == 0:
        return f"{stats['mean']:,.0f} [{low:,.0f}, {high:,.0f}]"
    return f"{stats['mean']:.{digits}f} [{low:.{digits}f}, {high:.{digits}f}]"


def seed_span(keys, joiner):
    """The seeds among `keys` as the text writes them: "1-3" for three or more consecutive ones, else joined."""
    numbers = [int(key) for key in keys if key.isdigit()]
    consecutive = len(numbers) > 2 and numbers == list(range(numbers[0], numbers[-1] + 1))
    return f"{numbers[0]}-{numbers[-1]}" if consecutive else joiner.join(map(str, numbers))


def expected_claims():
    """Per claim, the phrases its number cell must hold, each computed from the results files."""
    nav, long = results("navigation.json")["aggregates"], results("navigation_10M.json")["aggregates"]
    sc, mi = "state_coverage", "mutual_information"
    paper_baselines = ("diayn", "diayn-i", "dads", "dads-i")

    def gap(table, maze, algo, metric=sc):  # ReST's mean minus the algorithm's, from the unrounded means
        return table[maze]["rest"][metric]["mean"] - table[maze][algo][metric]["mean"]

    def improvement(table, maze, algo):  # P(ReST > it) in SC, as the study stored it
        return table[maze][algo][sc]["rest_improvement_probability"]

    def apart(table, maze, algo):  # ReST's interval wholly above the algorithm's
        return table[maze]["rest"][sc]["ci95"][0] > table[maze][algo][sc]["ci95"][1]

    def overlap(table, maze, algo):
        (low, high), (other_low, other_high) = table[maze]["rest"][sc]["ci95"], table[maze][algo][sc]["ci95"]
        return low <= other_high and other_low <= high

    grid = json.loads(subprocess.run([sys.executable, os.path.join(ROOT, "gridworld.py"), "--json"], cwd=ROOT,
                                     capture_output=True, text=True, check=True).stdout)
    degradation = results("navigation.json")["exploration_degradation"]
    seeds = [key for key in degradation["diayn_training"] if key.isdigit()]
    # the words of the table's claims: "intervals apart on 3 mazes, not on CenterMaze", "every seed pair on 9RoomMaze
    # only", "the intervals overlapping on all four", "the highest mean SC", "... means inside its interval"
    mazes_apart = [maze for maze in nav if apart(nav, maze, "diayn")]
    assert sorted(mazes_apart) == sorted(set(nav) - {"CenterMaze"})
    every_pair = [maze for maze in nav if all(improvement(nav, maze, algo) == 1 for algo in paper_baselines)]
    assert every_pair == ["9RoomMaze"]
    mi_gaps = [-gap(nav, maze, "diayn", mi) for maze in nav]
    ablation_gaps = [gap(nav, maze, "rest-parallel") for maze in nav]
    assert min(ablation_gaps) > 0 and all(overlap(nav, maze, "rest-parallel") for maze in nav)
    assert all(long[maze]["rest"][sc]["mean"] == max(c[sc]["mean"] for c in long[maze].values()) for maze in long)
    low, high = long["DoorMaze"]["rest"][sc]["ci95"]
    assert all(low <= long["DoorMaze"][algo][sc]["mean"] <= high for algo in ("dads-i", "rest-parallel"))
    locomotion = results("locomotion.json")["summaries"]
    robots, ant = locomotion[0]["summary"], locomotion[1]["summary"]["Ant-v5"]
    budget = results("halfcheetah.json")["summary"]["budget"]["arms"]
    speeds = results("skills_sps.json")["speeds"]
    sensitivity = results("sensitivity.json")["claim"]
    families = [f for name, f in results("tabular_study.json")["families"].items() if name.startswith(("3x3", "4x4"))]
    downstream = results("downstream_9RoomMaze.json")["aggregates"]
    # "over skills ReST's ..., level with the best, DIAYN-i's ...": the best other source's interval overlaps ReST's
    best = max((m for m in downstream if m not in ("flat", "untrained", "rest")),
               key=lambda m: downstream[m]["success"]["mean"])
    assert best == "diayn-i" and downstream["rest"]["success"]["ci95"][1] >= downstream[best]["success"]["ci95"][0]
    finetune = results("finetune_hopper.json")["summary"]
    ppo = results("ppo_check.json")["summary"]["Hopper-v4"]

    def independent_wins(maze, family):  # P(X-i > X) in SC over seed pairs
        from studies.plumbing.stats import probability_of_improvement
        return probability_of_improvement(*(list(nav[maze][a][sc]["per_seed"].values()) for a in (f"{family}-i", family)))
    # "DADS-i covers more than DADS in every seed pair on three mazes ... and in 80% of them on 9RoomMaze", "DIAYN
    # more than DIAYN-i"
    assert all(independent_wins(maze, "dads") == 1 for maze in nav if maze != "9RoomMaze")
    diayn_i_wins = [independent_wins(maze, "diayn") for maze in nav]
    assert max(diayn_i_wins) < 0.5
    behaviours = results("figure5.json")["robots"]
    kinds = {(robot, algo): {r["behaviour"] for skill in run["skills"] for r in skill}
             for robot, runs in behaviours.items() for algo, run in runs.items()}
    # "ReST's skills hop forward and dash, DIAYN's and DADS's stay in place; no skill of any method flips"
    assert {"travels forward", "dash"} <= kinds["Hopper-v4", "rest"]
    assert kinds["Hopper-v4", "diayn"] == kinds["Hopper-v4", "dads"] == {"in place"}
    assert not any(found & {"backflip", "front flip"} for found in kinds.values())
    tilt = behaviours["Hopper-v4"]["rest"]["ends_beyond_pitch"]

    def x_cells(robot, algo):
        return cell(robots[robot][algo]["x_coverage"], 1)

    return {
        "parallel training abandons explored states": [
            f"{round(grid['parallel']['coverage'] * 4)} of 4 states in parallel",
            f"{round(grid['rest']['coverage'] * 4)} of 4 with ReST",
            f"seeds {seed_span(seeds, ', ')}",
            f"{degradation['diayn_training']['mean_cells_50']:.0%} of the right room in training",
            f"converged {degradation['diayn_converged']['mean_cells_50']:.0%}",
            f"ReST {degradation['rest_converged']['mean_cells_50']:.0%}"],
        "ReST covers more than DIAYN on every maze": [
            f"9RoomMaze +{gap(nav, '9RoomMaze', 'diayn'):.2f}", cell(nav["9RoomMaze"]["rest"][sc]),
            cell(nav["9RoomMaze"]["diayn"][sc]), f"intervals apart on {len(mazes_apart)} mazes",
            f"not on CenterMaze (+{gap(nav, 'CenterMaze', 'diayn'):.2f}, P = {improvement(nav, 'CenterMaze', 'diayn'):.2f})",
            f"DoorMaze +{gap(nav, 'DoorMaze', 'diayn'):.2f}, P = {improvement(nav, 'DoorMaze', 'diayn'):.2f}"],
        "ReST covers more than every parallel baseline on every maze": [
            cell(nav["CenterMaze"]["dads-i"][sc]), cell(nav["CenterMaze"]["rest"][sc])],
        "ReST's MI is comparable to DIAYN's": [
            f"by {min(mi_gaps):.2f}-{max(mi_gaps):.2f}", cell(nav["9RoomMaze"]["rest"][mi]),
            cell(nav["9RoomMaze"]["diayn"][mi])],
        "one network per skill is \"not so different\"": [
            f"(CenterMaze {nav['CenterMaze']['dads-i'][sc]['mean']:.2f} against {nav['CenterMaze']['dads'][sc]['mean']:.2f})",
            f"in {independent_wins('9RoomMaze', 'dads'):.0%} of them on 9RoomMaze",
            f"(P(DIAYN-i > DIAYN) {min(diayn_i_wins):.2f}-{max(diayn_i_wins):.2f})"],
        "running, flipped running, backflip and dashing skills": [f"past {tilt[1]:g} rad of tilt"],
        "ReST needs more samples than DIAYN": [
            cell(long["DoorMaze"]["rest"][mi]), cell(long["DoorMaze"]["diayn"][mi]),
            f"levels off at {cell(long['9RoomMaze']['rest'][mi])}, {-gap(long, '9RoomMaze', 'diayn', mi):.2f} below"],
        "far-reaching skills on Hopper": [x_cells("Hopper-v4", "rest"), x_cells("Hopper-v4", "diayn")],
        "far-reaching skills on HalfCheetah": [
            x_cells("HalfCheetah-v4", "rest"), x_cells("HalfCheetah-v4", "diayn"),
            f"at 3M {cell(budget['rest_3M']['x_coverage'], 1)} against {cell(budget['diayn_3M']['x_coverage'], 1)}"],
        "far-reaching skills on Walker2d": [x_cells("Walker2d-v4", "rest"), x_cells("Walker2d-v4", "diayn")],
        "ReST computes more than DIAYN": [
            f"N = 50 trains at {speeds['rest']['50']['ratio_to_reference']:.0%} of its N = 10 speed",
            f"DIAYN at {speeds['diayn']['50']['ratio_to_reference']:.0%}",
            f"DIAYN-i {speeds['diayn-i']['50']['ratio_to_reference']:.0%}"],
        "Eq. 7's reward, trained in parallel": [
            f"by {min(ablation_gaps):.2f} to {max(ablation_gaps):.2f}", "all four",
            cell(nav["9RoomMaze"]["rest-parallel"][sc]),
            f"P = {improvement(nav, '9RoomMaze', 'rest-parallel'):.2f}"],
        "five times the budget": [
            cell(long["9RoomMaze"]["rest"][sc]), cell(long["DoorMaze"]["rest"][sc]),
            f"({long['DoorMaze']['dads-i'][sc]['mean']:.2f} and {long['DoorMaze']['rest-parallel'][sc]['mean']:.2f}) "
            "inside its interval"],
        "sensitivity to the settings": [
            *(f"{round(sensitivity[m]['share_above_upper'] * sensitivity[m]['rest_cells'])} of "
              f"{sensitivity[m]['rest_cells']} on {m}"
              for m in ("9RoomMaze", "DoorMaze")),
            f"DIAYN's best {cell(sensitivity['DoorMaze']['diayn_best'][sc])}"],
        "the 2x2 argument on random small worlds": [
            f"in {100 * min(f['rest_more'] for f in families):.0f}-{max(f['rest_more'] for f in families):.0%}",
            f"less in {100 * min(f['parallel_more'] for f in families):.1f}-"
            f"{max(f['parallel_more'] for f in families):.1%}"],
        "far-reaching skills on Ant": [
            f"{cell(ant['diayn']['xy_coverage'], 1)} x-y cells", f"ReST's {cell(ant['rest']['xy_coverage'], 1)}"],
        "skills for goal reaching": [
            f"flat PPO {cell(downstream['flat']['success'])}", f"ReST's {cell(downstream['rest']['success'])}",
            f"DIAYN-i's {cell(downstream['diayn-i']['success'])}"],
        "a skill as PPO's head start": [
            f"from ReST's best skill {cell(finetune['rest']['final_return'], 0)}",
            f"from scratch {cell(finetune['scratch']['final_return'], 0)}"],
        "rest.py's PPO against CleanRL's": [
            f"seed {', '.join(map(str, ppo['seeds']))}: {ppo['training_return']['mean']:,.0f} against CleanRL's "
            f"{ppo['cleanrl']['mean']:,} ± {ppo['cleanrl']['std']}"],
    }


def test_the_claims_table_holds_the_results_files_numbers_and_no_other():
    """Each row's number cell holds the phrases computed from results/*.json, and every number in it is one of
    theirs: a number that no results file gives fails here."""
    table, expected = claims(), expected_claims()
    for claim, phrases in expected.items():
        row = next(number for first, number in table.items() if first.startswith(claim))
        for phrase in phrases:
            assert phrase in row, (claim, phrase)
        allowed = set(NUMBER.findall(" ".join(phrases)))
        assert set(NUMBER.findall(row)) <= allowed, (claim, set(NUMBER.findall(row)) - allowed)
    assert len(table) == len(expected)  # every claim in the table is checked


def test_the_front_page_s_figure_and_install_numbers_are_the_results_files():
    """The hero figure's caption (seed 1's right-room shares) and what `make run` is compared with (the navigation
    study's ReST on DoorMaze) are read from results/navigation.json."""
    text = " ".join(read("README.md").split())
    navigation = results("navigation.json")
    seed_1 = {key: value["1"]["cells_50"] for key, value in navigation["exploration_degradation"].items()}
    assert f"DIAYN's skills visit {seed_1['diayn_training']:.0%} of the right room's 50 x 50 cells, (b) its " \
           f"converged skills {seed_1['diayn_converged']:.0%}, (c) ReST's {seed_1['rest_converged']:.0%}" in text
    def seeds(shares):  # "1 and 5", "1-3"
        return seed_span(shares, " and ")
    short = navigation["exploration_degradation"]["rest_converged"]
    long = results("navigation_10M.json")["exploration_degradation"]["rest_converged"]
    assert f"over seeds {seeds(short)}, {short['mean_cells_50']:.0%}; at 10M env steps (seeds {seeds(long)}), " \
           f"{long['mean_cells_50']:.0%}" in text
    rest = navigation["aggregates"]["DoorMaze"]["rest"]["state_coverage"]
    seeds = rest["per_seed"].values()
    assert f"(SC {cell(rest)} over {len(seeds)} seeds; single seeds {min(seeds):.2f}-{max(seeds):.2f})" in text


def test_the_docs_exploration_degradation_table_is_the_results_file_s():
    """docs/results.md's Figure 1 table: each seed's and the mean right-room share, of the 50 x 50 cells and (in
    brackets) of the 10 x 10 ones, from results/navigation.json's `exploration_degradation`."""
    shares = results("navigation.json")["exploration_degradation"]
    seeds = [key for key in shares["diayn_training"] if key.isdigit()]
    docs = read("docs", "results.md")
    assert f"| right room's 50 x 50 cells (10 x 10 cells) | {' | '.join(f'seed {s}' for s in seeds)} | mean |" in docs
    for key, label in (("diayn_training", "DIAYN, during training"), ("diayn_converged", "DIAYN, converged skills"),
                       ("rest_converged", "ReST, converged skills")):
        values = [(shares[key][s]["cells_50"], shares[key][s]["cells_10"]) for s in seeds]
        values.append((shares[key]["mean_cells_50"], shares[key]["mean_cells_10"]))
        assert f"| {label} | {' | '.join(f'{a:.0%} ({b:.0%})' for a, b in values)} |" in docs, label


def anchors(markdown):
    """The anchors GitHub gives a page's headings: lower case, punctuation dropped, spaces as hyphens."""
    return {re.sub(r"[^\w\- ]", "", line.lstrip("#").strip().lower()).replace(" ", "-")
            for line in markdown.splitlines() if line.startswith("#")}


def test_links_of_the_front_page_and_docs_lead_to_files_and_headings_that_exist():
    for page in ("README.md", "docs/results.md", "docs/implementation_details.md", "docs/tensorboard.md"):
        folder = os.path.dirname(os.path.join(ROOT, page))
        for target, anchor in re.findall(r"\]\(([^)#\s]*)(?:#([^)\s]+))?\)", read(page)):
            if target.startswith("http"):
                continue
            path = os.path.normpath(os.path.join(folder, target)) if target else os.path.join(ROOT, page)
            assert os.path.exists(path), (page, target)
            if anchor:
                with open(path) as f:
                    assert anchor in anchors(f.read()), (page, target, anchor)


def test_the_paper_to_code_table_names_code_that_exists():
    """Every function or class the README's paper-to-code table names is defined in the file it names."""
    text = read("README.md")
    table = text[text.index("| paper | code"):text.index("## What was reproduced")]
    for row in table.splitlines()[2:-1]:
        code = row.split(" | ")[-1]
        source = read(code.split(":")[0]) if code.startswith(("gridworld.py", "mazes.py")) else read("rest.py")
        for name in re.findall(r"`([A-Za-z_][\w.]*)`", code):
            module, _, name = name.rpartition(".")
            if module and module != "mazes":  # Class.method: the class, then the method
                assert f"class {module}" in source, module
            assert re.search(rf"^\s*(def|class) {name}\b|^{name} = ", source if module != "mazes" else
                             read("mazes.py"), re.M), name


def test_the_docs_navigation_readings_quote_the_results_files():
    """The readings of the navigation and 10M studies in docs/results.md: ReST's gap to DIAYN from the unrounded
    means, and 9RoomMaze's MI levelling off over the 10M study's last evaluations, 0.32 below DIAYN's."""
    docs = " ".join(read("docs", "results.md").split())
    nav = results("navigation.json")["aggregates"]
    long = results("navigation_10M.json")

    def gap(table, maze, metric="state_coverage"):
        return table[maze]["rest"][metric]["mean"] - table[maze]["diayn"][metric]["mean"]

    door = nav["DoorMaze"]["diayn"]["state_coverage"]["rest_improvement_probability"]
    assert f"DoorMaze against DIAYN (+{gap(nav, 'DoorMaze'):.2f}, P = {door:.2f})" in docs
    center = nav["CenterMaze"]["diayn"]["state_coverage"]["rest_improvement_probability"]
    assert f"CenterMaze against DIAYN (+{gap(nav, 'CenterMaze'):.2f}, P = {center:.2f}), where the intervals overlap" in docs
    assert f"largest on 9RoomMaze (+{gap(nav, '9RoomMaze'):.2f})" in docs
    assert max(nav, key=lambda maze: gap(nav, maze)) == "9RoomMaze"
    curve = long["curves"]["9RoomMaze"]["rest"]
    last = [(step, point["mean"]) for step, point in zip(curve["env_steps"], curve["mutual_information"])
            if step >= long["total_timesteps"] - 1_400_000]
    rest, diayn = (long["aggregates"]["9RoomMaze"][algo]["mutual_information"]["mean"] for algo in ("rest", "diayn"))
    assert f"at {rest:.2f} ({last[0][1]:.3f} to {last[-1][1]:.3f} over the last " \
           f"{(last[-1][0] - last[0][0]) / 1e6:.1f}M steps), {diayn - rest:.2f} below DIAYN's {diayn:.2f}" in docs


def test_the_default_run_ends_at_the_numbers_the_front_page_gives(tmp_path):
    """`make run`'s training, rest.py's defaults on DoorMaze (2M env steps, a few minutes): the fixed code paths make
    its SC and MI the same on every AVX2 x86-64 CPU, so the README can give them and this test holds them to it."""
    stated = re.search(r"\*\*SC (\d\.\d\d), MI (\d\.\d\d)\*\* \(seed 1\)", " ".join(read("README.md").split()))
    assert stated, "the README gives the default run's SC and MI"
    done = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--env-id", "DoorMaze-v0", "--runs-dir",
                           str(tmp_path), "--run-name", "default"], capture_output=True, text=True, timeout=1800)
    assert done.returncode == 0, done.stderr[-2000:]
    result = json.loads((tmp_path / "default" / "eval.json").read_text())
    assert result["env_steps"] == 2_000_000 and result["code_paths"]["fixed"]
    assert (f"{result['state_coverage']:.2f}", f"{result['mutual_information']:.2f}") == stated.groups()
