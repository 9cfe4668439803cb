"""The classroom notebooks: student versions with exercises to do, and their worked solutions.

notebooks/*.ipynb are the student versions: each exercise's answer cell (first line `# Answer: exercise ...`) holds
placeholders, and each part of it has a check cell (first line `# Check: exercise 1a`, ...) that fails with a hint
until it is answered. notebooks/solutions/ holds the same notebooks with the worked answers. Every notebook is picked
up, so a new one is tested as soon as it is added. The notebooks run at the reduced budget (REST_NOTEBOOK_BUDGET=small)
here; the committed copies keep the outputs of one full-budget run of the solutions, so they read well on a code host.
"""

import functools
import math
import os
import re
import subprocess
import sys
import tempfile
from decimal import ROUND_HALF_UP, Decimal
from pathlib import Path

import nbformat
import pytest
from nbclient import NotebookClient

from cli import refused_cli

ROOT = Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))  # the student versions
SOLUTIONS = ROOT / "notebooks" / "solutions"
FIGURES = ROOT / "notebooks" / "figures"  # the slide copies of the main figures, written by the full-budget run
CELL_TIMEOUT_S = 600
ANSWER, CHECK = "# Answer: exercise", "# Check: exercise"

# Deliberately wrong answers: (check cell, a line of the solution's answer cell, the wrong line put in its place).
WRONG_ANSWERS = {
    "01_exploration_degradation.ipynb": [
        ("# Check: exercise 1a", "return np.log(posterior) + np.log(len(paths))",
         "return np.log(posterior)"),  # Eq. 3 without its - log p(z)
        ("# Check: exercise 1b", "best_response(world, reward[z], paths[z]) for z",
         "best_response(world, reward[z], paths[0]) for z"),  # every tie broken toward skill 1's path
        ("# Check: exercise 2a", "for skill in range(len(paths)):",
         "for skill in reversed(range(len(paths))):"),  # the last skill moves first
        ("# Check: exercise 2b", "        paths = new_paths",
         "        new_paths = paths"),  # the new paths never kept: every round starts from the first rollouts
        ("# Check: exercise 3", "my_first_rollouts = [(0, 0, 0, 0, 0), (0, 0, 0, 0, 1),",
         "my_first_rollouts = [(0, 0, 0, 0, 0), (0, 0, 0, 0, 0),"),  # two identical first rollouts
        ("# Check: exercise 4b", "return np.log(2) - np.log(1 + np.exp(-alpha * rnd_error))",
         "return alpha * rnd_error / 2"),  # the mean of the two errors, Eq. 7's small-alpha limit only
        ("# Check: exercise 5a", "return math.log(others.shape[0]) - torch.logsumexp(-alpha * others, 0)",
         "return -torch.log(torch.exp(-alpha * others).mean(0))"),  # Eq. 7 as written: infinite for a large alpha
        ("# Check: exercise 5b", "return others.min(0).values", "return errors.min(0).values"),  # its own RND counted
    ],
    "02_mazes.ipynb": [
        ("# Check: exercise 1a", "my_visited[cells[:, 0], cells[:, 1]] = True",
         "my_visited[cells[:, 1], cells[:, 0]] = True"),  # indexed [y cell, x cell]
        ("# Check: exercise 1b", "my_state_coverage = (my_visited & reachable).sum() / reachable.sum()",
         "my_state_coverage = ((my_visited & reachable).sum() + 1) / reachable.sum()"),  # one cell too many
        ("# Check: exercise 2a", "return my_entropy(marginal) - my_entropy(given_skill).mean()",
         "return my_entropy(marginal) - my_entropy(given_skill).sum()"),  # the conditional entropies summed
        ("# Check: exercise 2b", "marginal = given_skill.mean(0)", "marginal = counts.sum(0) / counts.sum()"),  # pooled
    ],
    "03_locomotion.ipynb": [
        ("# Check: exercise 1a", "max(np.abs(path[:, 0]).max()", "max(np.abs(path[:, 1]).max()"),  # torso height
        ("# Check: exercise 1b", "path[-1, 0]", "path[-2, 0]"),  # one step before the end
        ("# Check: exercise 1c", "my_policy_inputs = reloaded.skills[0].actor[0].in_features",
         "my_policy_inputs = reloaded.reward_model.networks[0].predictor[0].in_features"),  # the RND's inputs
        ("# Check: exercise 1d", "my_rnd_inputs = reloaded.reward_model.networks[0].predictor[0].in_features",
         "my_rnd_inputs = reloaded.skills[0].actor[0].in_features"),  # the policy's inputs
        ("# Check: exercise 2", "for skill in range(num_skills) for _ in range(epochs_per_skill)]",
         "for _ in range(epochs_per_skill) for skill in range(num_skills)]"),  # the skills interleaved, as in parallel
    ],
}


def execute(notebook, directory: Path, allow_errors=False):
    """Run every cell of `notebook` in a fresh python3 kernel started in `directory`; raises on a cell's error
    unless allow_errors, in which case the errors are stored as outputs and the run goes on."""
    client = NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3", allow_errors=allow_errors,
                            resources={"metadata": {"path": str(directory)}})
    client.execute()
    return notebook


def code_cells(notebook):
    return [cell for cell in notebook.cells if cell.cell_type == "code"]


def first_line(cell):
    return cell.source.splitlines()[0] if cell.source else ""


def is_answer(cell):
    return cell.cell_type == "code" and first_line(cell).startswith(ANSWER)


def is_check(cell):
    return cell.cell_type == "code" and first_line(cell).startswith(CHECK)


def errors(cell):
    return [output for output in cell.get("outputs", []) if output.output_type == "error"]


def texts(notebook):
    return [output.get("text", "") for cell in code_cells(notebook) for output in cell.outputs]


@pytest.fixture(autouse=True)
def figures_elsewhere(tmp_path, monkeypatch):
    """Every notebook run here writes its slide figures to a temporary folder, never to notebooks/figures/."""
    monkeypatch.setenv("REST_NOTEBOOK_FIGURES", str(tmp_path / "figures"))


@functools.cache
def solution_run(name):
    """The solution notebook run top to bottom at the small budget in a fresh kernel, cwd notebooks/solutions/,
    and then, in the same kernel, every wrong answer of WRONG_ANSWERS followed by its check cell.
    Returns (the run's cells of the notebook, [(wrong answer's check marker, the check cell's run)], the names of
    the figure files the run wrote)."""
    notebook = nbformat.read(SOLUTIONS / name, as_version=4)
    length = len(notebook.cells)
    by_marker = {first_line(cell): cell for cell in notebook.cells if is_answer(cell) or is_check(cell)}
    answers = [cell for cell in notebook.cells if is_answer(cell)]
    for marker, right, wrong in WRONG_ANSWERS[name]:
        answer = next(cell for cell in reversed(answers)
                      if notebook.cells.index(cell) < notebook.cells.index(by_marker[marker]))
        assert right in answer.source, f"{marker}: the solution's answer cell no longer has {right!r}"
        notebook.cells += [nbformat.v4.new_code_cell(answer.source.replace(right, wrong)),
                           nbformat.v4.new_code_cell(by_marker[marker].source)]
    before = os.environ.get("REST_NOTEBOOK_FIGURES")
    with tempfile.TemporaryDirectory() as figures:
        os.environ["REST_NOTEBOOK_FIGURES"] = figures  # the kernel inherits this process's environment
        try:
            execute(notebook, SOLUTIONS, allow_errors=True)
        finally:
            if before is None:
                del os.environ["REST_NOTEBOOK_FIGURES"]
            else:
                os.environ["REST_NOTEBOOK_FIGURES"] = before
        written = sorted(path.name for path in Path(figures).iterdir())
    notebook.cells, appended = notebook.cells[:length], notebook.cells[length:]
    return notebook, [(marker, appended[2 * k + 1], appended[2 * k])
                      for k, (marker, _, _) in enumerate(WRONG_ANSWERS[name])], written


def test_notebook_kernel_runs_this_python():
    """The 'python3' kernel the notebooks run in is this interpreter (the project's venv), not another Python."""
    notebook = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("import sys; print(sys.prefix)")])
    output = execute(notebook, Path.cwd()).cells[0].outputs[0]
    assert output.text.strip() == sys.prefix  # the environment, not the binary a venv's python links to


def test_every_notebook_has_its_solution_and_wrong_answers_to_catch():
    """notebooks/ and notebooks/solutions/ hold the same notebooks, and each has wrong answers tested."""
    assert NOTEBOOKS, "no notebook found"
    assert [path.name for path in NOTEBOOKS] == sorted(path.name for path in SOLUTIONS.glob("*.ipynb"))
    assert sorted(WRONG_ANSWERS) == [path.name for path in NOTEBOOKS]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_student_notebook_is_its_solution_but_for_the_answers(path):
    """the student notebook is the solution with placeholders in the answer cells; each exercise has an
    answer cell and after it at least one check cell, and the checks are the same in both."""
    student, solution = nbformat.read(path, as_version=4), nbformat.read(SOLUTIONS / path.name, as_version=4)
    assert [(cell.cell_type, first_line(cell)) for cell in student.cells] == \
           [(cell.cell_type, first_line(cell)) for cell in solution.cells]
    assert any(is_check(cell) for cell in student.cells), "no exercise check cell"
    checks = [first_line(cell) for cell in student.cells if is_check(cell)]
    assert len(set(checks)) == len(checks), f"two check cells with one marker: {checks}"
    seen_answer = False
    for mine, theirs in zip(student.cells, solution.cells):
        seen_answer = seen_answer or is_answer(mine)
        if is_check(mine):
            assert seen_answer, f"{first_line(mine)} comes before any answer cell"
        if is_answer(mine):
            assert mine.source != theirs.source and "..." in mine.source, f"{first_line(mine)}: no placeholder"
        else:
            assert mine.source == theirs.source, f"differs from the solution: {first_line(mine)!r}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_solution_runs_top_to_bottom_at_the_small_budget_and_its_checks_pass(path, monkeypatch):
    """each solution runs top to bottom in a fresh kernel, cwd notebooks/solutions/, with
    REST_NOTEBOOK_BUDGET=small, and every check cell prints that the answer is correct."""
    monkeypatch.setenv("REST_NOTEBOOK_BUDGET", "small")  # the kernel inherits this process's environment
    notebook, _, _ = solution_run(path.name)
    assert not [first_line(cell) for cell in code_cells(notebook) if errors(cell)]
    assert any("REST_NOTEBOOK_BUDGET=small" in text for text in texts(notebook))
    for cell in filter(is_check, notebook.cells):
        assert "correct" in "".join(output.get("text", "") for output in cell.outputs).lower(), first_line(cell)


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_wrong_answers_fail_their_check_cell(path, monkeypatch):
    """a wrong answer put in the solution's answer cell makes its check cell raise an AssertionError."""
    monkeypatch.setenv("REST_NOTEBOOK_BUDGET", "small")
    _, wrong_runs, _ = solution_run(path.name)
    for marker, check, answer in wrong_runs:
        assert not errors(answer), f"{marker}: the wrong answer cell itself failed"
        assert [output.ename for output in errors(check)] == ["AssertionError"], f"{marker} let a wrong answer pass"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_solution_run_writes_the_slide_figures_committed_in_notebooks_figures(path, monkeypatch):
    """running the solution writes its main figures as PNG and SVG, and they are the files notebooks/figures/ holds
    for that notebook; the committed run's outputs say it wrote each one, and docs/teaching.md lists each one."""
    monkeypatch.setenv("REST_NOTEBOOK_BUDGET", "small")
    _, _, written = solution_run(path.name)
    stems = sorted({Path(name).stem for name in written})
    assert stems, "the notebook saves no figure for slides"
    assert written == sorted(f"{stem}.{suffix}" for stem in stems for suffix in ("png", "svg"))
    assert all(stem.startswith(path.name[:3]) for stem in stems), f"a figure not named after its notebook: {stems}"
    assert written == sorted(figure.name for figure in FIGURES.glob(path.name[:3] + "*")), "notebooks/figures/ differs"
    committed = "\n".join(texts(nbformat.read(SOLUTIONS / path.name, as_version=4)))
    teaching = (ROOT / "docs" / "teaching.md").read_text()
    for stem in stems:
        assert f"for slides: {stem}.png and {stem}.svg" in committed, f"the committed run did not write {stem}"
        assert f"notebooks/figures/{stem}.png" in teaching, f"docs/teaching.md does not list {stem}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_student_notebook_fails_exactly_at_its_check_cells(path, monkeypatch):
    """the student notebook as shipped, run top to bottom at the small budget with errors allowed, cwd
    notebooks/, raises an AssertionError in every exercise check cell and nowhere else: no exercise is run-this-cell."""
    monkeypatch.setenv("REST_NOTEBOOK_BUDGET", "small")
    notebook = execute(nbformat.read(path, as_version=4), path.parent, allow_errors=True)
    failed = [first_line(cell) for cell in code_cells(notebook) if errors(cell)]
    assert failed == [first_line(cell) for cell in notebook.cells if is_check(cell)]
    assert all(output.ename == "AssertionError" for cell in code_cells(notebook) for output in errors(cell))
    assert any("REST_NOTEBOOK_BUDGET=small" in text for text in texts(notebook))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_solution_keeps_the_outputs_of_one_full_budget_run(path):
    """the committed solution was run top to bottom at the full budget and stores its figures and text,
    without timings and without paths of the machine it ran on."""
    notebook = nbformat.read(SOLUTIONS / path.name, as_version=4)
    cells = code_cells(notebook)
    assert [cell.execution_count for cell in cells] == list(range(1, len(cells) + 1)), "run once, top to bottom"
    outputs = [output for cell in cells for output in cell.outputs]
    assert not [output for output in outputs if output.output_type == "error"]
    assert any("image/png" in output.get("data", {}) for output in outputs), "no figure is stored"
    assert any("REST_NOTEBOOK_BUDGET=full" in text for text in texts(notebook)), "not a full-budget run"
    silent = [first_line(cell) for cell in cells
              if ("print(" in cell.source or "plt.show()" in cell.source)
              and "def " not in cell.source and not cell.outputs]
    assert not silent, f"cells that print or plot but store no output: {silent}"
    assert not [first_line(cell) for cell in cells if "execution" in cell.metadata], "timings are stored"
    machine_paths = [text for text in texts(notebook)
                     if str(ROOT) in text or tempfile.gettempdir() + "/" in text or "/work/" in text]
    assert not machine_paths, f"outputs that print a path of this machine: {machine_paths}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_student_notebook_keeps_the_solution_outputs_but_for_the_exercises(path):
    """the committed student notebook stores the solution's outputs, except in the answer and check cells,
    which store none (they would give the answers away)."""
    student, solution = nbformat.read(path, as_version=4), nbformat.read(SOLUTIONS / path.name, as_version=4)
    for mine, theirs in zip(code_cells(student), code_cells(solution)):
        if is_answer(mine) or is_check(mine):
            assert not mine.outputs and mine.execution_count is None, f"{first_line(mine)} stores an output"
        else:
            assert (mine.outputs, mine.execution_count) == (theirs.outputs, theirs.execution_count), first_line(mine)
        assert "execution" not in mine.metadata, f"{first_line(mine)} stores a timing"


# The text checked is every markdown cell, less the parts whose numbers are not results: references to the paper's
# sections ("Sections 3.1 and 3.2"), inline code (`--alpha 10`, a flag to try) and "log N = x" (checked as arithmetic).
SECTION = re.compile(r"Sections? \d+(?:\.\d+)*(?:(?:,| and| to) \d+(?:\.\d+)*)*")
CODE = re.compile(r"`[^`\n]*`")
LOGARITHM = re.compile(r"log (?P<n>\d+) (?:=|≈|\\approx) (?P<value>\d+\.\d+)")
# The numbers checked: counts "14 of (the/those) 50" and "50/50", numbers with thousands commas, decimals, percentages.
# Plain small integers (state, step and skill numbers) are left out.
NUMBER = re.compile(r"(?<![\w.,/^$-])(?:(?P<count>\d+) of (?:the |those )?(?P<total>\d+)|(?P<ratio>\d+/\d+)"
                    r"|(?P<thousands>\d{1,3}(?:,\d{3})+)|(?P<decimal>\d*\.\d+)|(?P<percent>\d+(?:\.\d+)?)%)"
                    r"(?![\w/%]|\.\d|,\d)")
OUTPUT_NUMBER = re.compile(r"(?<![\w.])\d[\d,]*(?:\.\d+)?%?")
# Numbers the text may give that no output prints: (notebook, number as written): the reason.
NOT_OUTPUTS = {
    ("01_exploration_degradation.ipynb", "78,000"): "the size of the search that found the cycling world, run offline",
    ("02_mazes.ipynb", "0.10"): "the SC of a made-up example: ten skills in ten cells of 100",
    ("03_locomotion.ipynb", "1,280"): "the small budget's steps, printed only when run at the small budget",
    ("03_locomotion.ipynb", "90,112"): "the fallback training's steps, printed only when the saved runs are missing",
    ("03_locomotion.ipynb", "8,192"): "the fallback training's RND phase, printed only when the saved runs are missing",
    ("03_locomotion.ipynb", "40,960"): "the fallback training's round, printed only when the saved runs are missing",
    ("03_locomotion.ipynb", "1%"): "the saved runs' steps against the authors' 100M, a ratio stated in the text",
    ("03_locomotion.ipynb", "2,458"): "the return of rest.py --algo ppo on Hopper, from docs/results.md",
    ("03_locomotion.ipynb", "2,383"): "CleanRL's PPO return on Hopper, from its published results",
}


def checked_text(cell):
    """A markdown cell's text without its section references, inline code and logarithms."""
    return LOGARITHM.sub(" ", SECTION.sub(" ", CODE.sub(" ", cell.source)))


def printed(number, outputs):
    """Whether `number` (a decimal or an integer as the text writes it, commas allowed) is printed in `outputs`:
    the same digits, or an output with at least as many decimals that rounds (half up) to it."""
    value = Decimal(number.replace(",", ""))
    places = max(0, -value.as_tuple().exponent)
    for token in outputs:
        printed_value = Decimal(token.replace(",", ""))
        if max(0, -printed_value.as_tuple().exponent) >= places and \
                printed_value.quantize(Decimal(1).scaleb(-places), rounding=ROUND_HALF_UP) == value:
            return True
    return False


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_solution_text_gives_only_numbers_its_outputs_print(path):
    """every number in the notebook's text, from its introduction to the Discussion and the "Change this" table, is
    printed by the committed run's outputs, which read the studies' numbers from results/: the text cannot drift
    from the run or from the results files (a re-made results file with other numbers fails here after a re-run)."""
    notebook = nbformat.read(SOLUTIONS / path.name, as_version=4)
    output_text = "\n".join(texts(notebook))
    tokens = OUTPUT_NUMBER.findall(output_text)
    plain, percents = [t for t in tokens if not t.endswith("%")], [t[:-1] for t in tokens if t.endswith("%")]
    unprinted = []
    for cell in notebook.cells:
        if cell.cell_type != "markdown":
            continue
        for match in NUMBER.finditer(checked_text(cell)):
            if (path.name, match.group()) in NOT_OUTPUTS:
                continue
            if match["count"]:
                found = printed(match["count"], plain) and printed(match["total"], plain)
            elif match["ratio"]:
                found = re.search(rf"(?<!\d){match['ratio']}(?!\d)", output_text) is not None
            elif match["percent"]:
                found = printed(match["percent"], percents)
            else:
                found = printed(match["thousands"] or match["decimal"], plain)
            if not found:
                unprinted.append(match.group())
    assert not unprinted, f"numbers in the text that no output prints: {unprinted}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_solution_text_gives_logarithms_right(path):
    """each "log N = x" of the text (MI's ceiling with N skills, Eq. 3's rewards) is log N to the digits given."""
    notebook = nbformat.read(SOLUTIONS / path.name, as_version=4)
    stated = [match for cell in notebook.cells if cell.cell_type == "markdown"
              for match in LOGARITHM.finditer(CODE.sub(" ", cell.source))]
    wrong = [match.group() for match in stated
             if Decimal(math.log(int(match["n"]))).quantize(Decimal(match["value"]), rounding=ROUND_HALF_UP)
             != Decimal(match["value"])]
    assert not wrong, f"logarithms the text gives wrong: {wrong}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_committed_solution_text_gives_the_full_budget_time_its_last_cell_prints(path):
    """the run time the text gives for the full budget ("... s at the full budget") is the one the committed
    run printed ("notebook ran in ... s at REST_NOTEBOOK_BUDGET=full")."""
    notebook = nbformat.read(SOLUTIONS / path.name, as_version=4)
    ran_in = re.findall(r"notebook ran in ([\d.]+ s) at REST_NOTEBOOK_BUDGET=full", "\n".join(texts(notebook)))
    stated = re.findall(r"([\d.]+ s) at the full budget",
                        "\n".join(cell.source for cell in notebook.cells if cell.cell_type == "markdown"))
    assert len(ran_in) == 1 and stated and set(stated) == set(ran_in), (stated, ran_in)


# The grader, notebooks/grade.py: its checks live outside the student copies and look at what the student's code
# computes, so it must give full marks to the solutions and none to the shipped copies or to the wrong answers above.
def grader():
    import importlib.util
    spec = importlib.util.spec_from_file_location("grade", ROOT / "notebooks" / "grade.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def part_of(marker):
    return marker[len(CHECK):].strip()


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_grader_gives_full_marks_to_the_solution_and_none_to_the_shipped_student_copy(path):
    """python notebooks/grade.py marks every part of the solution right and every part of the student copy as shipped
    wrong, and it grades a part for every check cell of the notebook."""
    grade = grader()
    solution, student = grade.grade(SOLUTIONS / path.name), grade.grade(path)
    checks = [part_of(first_line(cell)) for cell in nbformat.read(path, as_version=4).cells if is_check(cell)]
    assert [part for part, _, _ in solution] == checks == [part for part, _, _ in student]
    assert [(part, why) for part, mark, why in solution if not mark] == []
    assert [part for part, mark, _ in student if mark] == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_grader_marks_every_wrong_answer_wrong(path, tmp_path):
    """the solution with every wrong answer of WRONG_ANSWERS put in its answer cells gets no mark from the grader:
    its checks catch each wrong answer on inputs of their own, not only the notebook's check cells."""
    notebook = nbformat.read(SOLUTIONS / path.name, as_version=4)
    for marker, right, wrong in WRONG_ANSWERS[path.name]:
        cells = [cell for cell in notebook.cells if is_answer(cell) and right in cell.source]
        assert len(cells) == 1, f"{marker}: {right!r} is in {len(cells)} answer cells"
        cells[0].source = cells[0].source.replace(right, wrong)
    nbformat.write(notebook, tmp_path / path.name)
    marks = grader().grade(tmp_path / path.name)
    wrong_parts = {part_of(marker) for marker, _, _ in WRONG_ANSWERS[path.name]}
    assert wrong_parts <= {part for part, _, _ in marks}
    assert [part for part, mark, _ in marks if mark and part in wrong_parts] == []


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda path: path.name)
def test_the_notebook_runs_on_the_fixed_code_paths(path):
    """Its first cell imports code_paths before numpy, matplotlib and torch, so a student's run trains to the numbers
    the text gives on any AVX2 CPU; no stored output says that the paths were not the fixed ones."""
    for notebook in (nbformat.read(path, as_version=4), nbformat.read(SOLUTIONS / path.name, as_version=4)):
        first = code_cells(notebook)[0].source
        others = [first.index(f"import {name}") for name in ("numpy", "matplotlib", "torch") if f"import {name}" in first]
        assert others and first.index("import code_paths") < min(others)
        assert not any("code paths are not the fixed" in text for text in texts(notebook))


@pytest.mark.parametrize("content, named", [
    (None, "is not a notebook that can be read (FileNotFoundError"),
    ("hello {", "is not a notebook that can be read (NotJSONError"),
    (nbformat.writes(nbformat.v4.new_notebook(cells=[nbformat.v4.new_markdown_cell("# Another notebook")])),
     "is not one of the course notebooks (its title is '# Another notebook')"),
    ("fifo", "is not a regular file"),
], ids=["missing", "not JSON", "another notebook", "a FIFO"])
def test_the_grader_refuses_a_file_that_is_no_course_notebook_in_one_line(tmp_path, content, named):
    """python notebooks/grade.py on a file it cannot grade: one line naming the file, exit status 2, no traceback."""
    path = tmp_path / "student.ipynb"
    if content == "fifo":
        os.mkfifo(path)
    elif content is not None:
        path.write_text(content)
    done = subprocess.run([sys.executable, str(ROOT / "notebooks" / "grade.py"), str(path)], capture_output=True,
                          text=True, timeout=120)
    line = refused_cli(done)
    assert line.startswith(f"grade.py: error: {str(path)!r} ") and named in line
