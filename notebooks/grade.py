"""Mark a student's notebook: run it in a fresh kernel and check each exercise part with checks kept here.

    python notebooks/grade.py STUDENT.ipynb [--budget small|full]

The notebook is recognised by its title (the first line of its first cell), so a renamed copy grades too. It runs
top to bottom in a fresh python3 kernel started in notebooks/, with REST_NOTEBOOK_BUDGET=small unless --budget
says otherwise, its figures written to a temporary folder, and errors allowed (a wrong answer's own check cell
fails; the run goes on). Right after each answer cell (first line `# Answer: exercise ...`) the grader runs its
checks of that exercise, each in a copy of the kernel's namespace, so that a check never changes the student's
variables. A check looks at what the student's code computes: a function is called on fresh random inputs and
compared with rest.py's, gridworld.py's or mazes.py's own; a number is compared with what the student's own run
gives, never with a stored output, so a mark does not depend on the CPU. Each part is worth one mark; the
notebook's own check cells are hints only, and the exercises that are predictions (01's 4a and 4c) have no check.
"""

import argparse
import os
import secrets
import sys
import tempfile
import warnings
from pathlib import Path

import nbformat
from nbclient import NotebookClient

HERE = Path(__file__).resolve().parent
CELL_TIMEOUT_S = 600
ANSWER = "# Answer: exercise"

# Eq. 7 (HARD_MIN False) or Eq. 6 (True) against rest.py's own, on fresh random batches with ties and large alphas;
# the student's function may not call rest.rest_reward.
REST_REWARD_CHECK = """
import torch
import rest
reference = rest.rest_reward


def forbidden(*args, **kwargs):
    raise AssertionError("my_rest_reward calls rest.rest_reward")


generator = torch.Generator()
generator.seed()  # inputs the student has not seen
rest.rest_reward = forbidden
try:
    for alpha in ((1.0,) if HARD_MIN else (0.03, 0.7, 4.0, 40.0, 4000.0)):
        for num_skills in range(2, 8):
            batch = int(torch.randint(1, 100, (), generator=generator))
            errors = torch.rand(num_skills, batch, generator=generator) * 5
            errors[:, ::3] = errors[:1, ::3]  # ties: every skill's error the same
            errors[:, 1::5] = 0.0  # states every skill visited
            for skill in range(num_skills):
                mine, theirs = my_rest_reward(errors.clone(), skill, alpha, hard_min=HARD_MIN), \
                    reference(errors, skill, alpha, hard_min=HARD_MIN)
                assert torch.is_tensor(mine) and mine.shape == theirs.shape, "one reward per state"
                assert torch.isfinite(mine).all(), f"not finite at alpha {alpha}"
                assert torch.allclose(mine, theirs, rtol=1e-5, atol=1e-4), f"alpha {alpha}, {num_skills} skills"
finally:
    rest.rest_reward = reference
"""
# I(S; Z) against mazes.py's own: on the student's own rollouts with equal numbers of positions per skill (UNEQUAL
# False), or on fresh made-up skills with unequal numbers (True); the student's function may not call mazes'.
MUTUAL_INFORMATION_CHECK = """
import numpy as np
import mazes
reference = mazes.mutual_information


def forbidden(*args, **kwargs):
    raise AssertionError("my_mutual_information calls mazes.mutual_information")


rng = np.random.default_rng()  # inputs the student has not seen
if UNEQUAL:
    cases = [[np.clip(rng.normal(rng.uniform(0.1, 0.9, 2), rng.uniform(0.01, 0.4), (rng.integers(1, 500), 2)), 0, 1)
              for _ in range(rng.integers(2, 9))] for _ in range(30)]
else:
    runs = [[np.concatenate(skill) for skill in diayn_skills], [np.concatenate(skill) for skill in rest_skills]]
    cases = runs + [[run[i] for i in rng.choice(len(run), rng.integers(2, len(run) + 1), replace=False)]
                    for run in runs for _ in range(5)]  # subsets of the skills
mazes.mutual_information = forbidden
try:
    for case in cases:
        assert np.isclose(my_mutual_information(case), reference(case, bins=10)), f"{len(case)} skills"
finally:
    mazes.mutual_information = reference
"""

# The parallel (PARADIGM "parallel") or the recurrent ("rest") paradigm of gridworld.py as the student wrote it, on
# fresh random worlds of every family of studies/tabular_study.py, against gridworld's own; the student's functions
# may not call gridworld's paradigms. PART: "a" one round (and for parallel, Eq. 3's reward), "b" the whole of it.
PARADIGM_CHECK = """
import numpy as np
import gridworld
from studies.tabular_study import FAMILIES, cases


def as_paths(paths):
    return tuple(tuple(int(state) for state in path) for path in paths)


def forbidden(*args, **kwargs):
    raise AssertionError("the answer calls gridworld's own paradigm")


rng = np.random.default_rng()  # worlds and first rollouts the student has not seen
worlds = [case for family in FAMILIES[1:] for case in cases(family, 12, rng)]
alphas = 10 ** rng.uniform(-1.5, 1.5, len(worlds))
if PARADIGM == "parallel":
    student = my_parallel_reward if PART == "a" else my_parallel_round
    expected = [(gridworld.parallel_reward(world, init), gridworld.train_parallel(world, init, max_rounds=1).skills)
                for world, init in worlds]
else:
    student = my_rest_round if PART == "a" else my_train_rest
    expected = [gridworld.train_rest(world, init, alpha=alpha, max_rounds=1 if PART == "a" else 100)
                for (world, init), alpha in zip(worlds, alphas)]
names = ("parallel_reward", "train_parallel", "train_rest")
in_module = {name: getattr(gridworld, name) for name in names}
in_notebook = {name: student.__globals__[name] for name in names if name in student.__globals__}
try:
    for name in names:
        setattr(gridworld, name, forbidden)
    student.__globals__.update({name: forbidden for name in in_notebook})
    for (world, init), alpha, reference in zip(worlds, alphas, expected):
        if PARADIGM == "parallel" and PART == "a":
            mine = np.asarray(my_parallel_reward(world.n_states, init))
            assert mine.shape == reference[0].shape and np.allclose(mine, reference[0]), "not Eq. 3's reward"
        elif PARADIGM == "parallel":
            assert as_paths(my_parallel_round(world, init)) == reference[1], "not one round of parallel training"
        elif PART == "a":
            assert as_paths(my_rest_round(world, init, alpha=alpha)) == reference.skills, f"alpha {alpha:.3g}"
        elif reference.status == "converged":
            assert as_paths(my_train_rest(world, init, alpha=alpha)) == reference.skills, f"alpha {alpha:.3g}"
finally:
    for name, function in in_module.items():
        setattr(gridworld, name, function)
    student.__globals__.update(in_notebook)
"""

# The notebooks' titles, and for each the checks of every exercise part: (the answer cell's first line, part, source).
# A check's source raises (an AssertionError, or any error) when the part is wrong.
CHECKS = {
    "# Exploration degradation: why skills trained together give up shared states": [
        ("# Answer: exercise 1", "1a", PARADIGM_CHECK.replace("PARADIGM", '"parallel"').replace("PART", '"a"')),
        ("# Answer: exercise 1", "1b", PARADIGM_CHECK.replace("PARADIGM", '"parallel"').replace("PART", '"b"')),
        ("# Answer: exercise 2", "2a", PARADIGM_CHECK.replace("PARADIGM", '"rest"').replace("PART", '"a"')),
        ("# Answer: exercise 2", "2b", PARADIGM_CHECK.replace("PARADIGM", '"rest"').replace("PART", '"b"')),
        ("# Answer: exercise 3", "3", """
from gridworld import GridWorld, check_paths, train_parallel, train_rest
grid = GridWorld(rows=3, cols=3, start=0, horizon=4)
paths = check_paths(grid, my_first_rollouts)  # raises on an illegal path
assert len(paths) == 3 and len(set(paths)) == 3, "three different paths"
lost = set().union(*paths) - set().union(*train_parallel(grid, paths).skills)
assert lost & set().union(*train_rest(grid, paths).skills), "no explored state that parallel drops and ReST keeps"
"""),
        ("# Answer: exercise 4", "4b", """
import numpy as np
from gridworld import GridWorld, rest_reward
rng = np.random.default_rng()
for alpha, error in zip(10 ** rng.uniform(-2, 1.5, 20), rng.uniform(0.1, 3.0, 20)):  # values the notebook never shows
    exact = rest_reward(GridWorld(), ((0, 0, 0), (0, 1, 1), (0, 2, 2)), 0, alpha=alpha, rnd_error=error)[1]
    assert np.isclose(my_one_other_reward(alpha, error), exact), (alpha, error)
"""),
        ("# Answer: exercise 5", "5a", REST_REWARD_CHECK.replace("HARD_MIN", "False")),
        ("# Answer: exercise 5", "5b", REST_REWARD_CHECK.replace("HARD_MIN", "True")),
    ],
    "# Exploration degradation in a maze: ReST against DIAYN on DoorMaze": [
        ("# Answer: exercise 1", "1a", """
import numpy as np
import mazes
first = [skill[0] for skill in diayn_skills]  # the student's own run's rollouts
assert np.shape(my_visited) == (10, 10)
assert np.array_equal(np.asarray(my_visited, bool), mazes.cell_counts(first, bins=10).sum(0).reshape(10, 10) > 0)
"""),
        ("# Answer: exercise 1", "1b", """
import numpy as np
import mazes
first = [skill[0] for skill in diayn_skills]
assert np.isclose(my_state_coverage,
                  mazes.state_coverage(first, bins=10, cells=mazes.reachable_cells(mazes.MAZES["DoorMaze"])))
"""),
        ("# Answer: exercise 2", "2a", MUTUAL_INFORMATION_CHECK.replace("UNEQUAL", "False")),
        ("# Answer: exercise 2", "2b", MUTUAL_INFORMATION_CHECK.replace("UNEQUAL", "True")),
    ],
    "# Posing or going somewhere: ReST against DIAYN on the Hopper robot": [
        ("# Answer: exercise 1", "1a", """
import numpy as np
assert np.shape(my_max_abs_x) == (len(rest_paths),)  # rest_paths: the rollouts of the student's own run
assert np.allclose(my_max_abs_x, [max(np.abs(path[:, 0]).max() for path in skill) for skill in rest_paths])
"""),
        ("# Answer: exercise 1", "1b", """
import numpy as np
assert np.shape(my_final_x) == (len(rest_paths),)
assert np.allclose(my_final_x, [np.mean([path[-1, 0] for path in skill]) for skill in rest_paths])
"""),
        ("# Answer: exercise 1", "1c", """
import rest
assert my_policy_inputs == rest.load_run(rest_dir)[1].skills[0].actor[0].in_features
"""),
        ("# Answer: exercise 1", "1d", """
import rest
assert my_rnd_inputs == rest.load_run(rest_dir)[1].reward_model.networks[0].predictor[0].in_features
"""),
        ("# Answer: exercise 2", "2", """
import random
import rest


def reference(num_skills, epochs_per_skill, total_timesteps, batch):  # rest.train's loops, step by step
    step, order = num_skills * batch, []  # after the initial phase: one batch per skill
    iterations = (total_timesteps - num_skills * batch) // batch
    for round in range(max(0, -(-iterations // (num_skills * epochs_per_skill)))):
        for skill in range(num_skills):
            for _ in range(epochs_per_skill):
                if step + batch <= total_timesteps:
                    order.append((round, skill))
                    step += batch
    return order


rng = random.Random()  # budgets the student has not seen
for _ in range(200):
    N, M, batch = rng.randint(1, 12), rng.randint(1, 25), rng.choice([64, 256, 1000, 2048])
    T = batch * rng.randint(0, 400) + rng.randint(0, batch - 1)
    mine = [tuple(map(int, pair)) for pair in my_schedule(N, M, T, batch)]
    assert mine == reference(N, M, T, batch), (N, M, T, batch)
run = rest.load_run(rest_dir)[0]  # the student's own ReST run
batch = run.num_envs * run.num_steps
assert (run.num_skills + len(my_schedule(run.num_skills, run.epochs_per_skill, run.total_timesteps, batch))) * batch \
    == rest_eval["env_steps"]
"""),
    ],
}


def title(notebook):
    cells = [cell for cell in notebook.cells if cell.source.strip()]
    return cells[0].source.strip().splitlines()[0] if cells else ""


def grader_cell(mark, source):
    """A cell that runs one check in a copy of the student's namespace and prints its verdict on one line, after
    `mark`, a token the student's code cannot know."""
    return nbformat.v4.new_code_cell(
        f"try:\n"
        f"    exec({source!r}, dict(globals()))\n"
        f"    print({mark + ' ok'!r})\n"
        f"except BaseException as grade_error:  # a missing name, an error in the student's code, a wrong answer\n"
        f"    print({mark + ' wrong'!r}, type(grade_error).__name__, str(grade_error)[:200])\n"
        f"    del grade_error\n")


def refuse(line):
    """A file that is not a course notebook: one line on stderr naming it, exit status 2 (as rest.py refuses a value)."""
    print(f"grade.py: error: {line}", file=sys.stderr)
    raise SystemExit(2)


def grade(path, budget="small"):
    """Run the notebook at `path` with its grader checks; returns [(part, mark 0 or 1, what the check said)]."""
    if os.path.isfile(path) and os.path.getsize(path) > 2**28:  # a course notebook with its outputs: a few MB
        refuse(f"{str(path)!r} is larger than 256 MB: not a course notebook")
    if os.path.exists(path) and not os.path.isfile(path):  # a FIFO or a device would never end
        refuse(f"{str(path)!r} is not a regular file")
    try:
        with warnings.catch_warnings():  # an older notebook's cells without ids: nbformat adds them, no more
            warnings.simplefilter("ignore")
            notebook = nbformat.read(path, as_version=4)
        checks = CHECKS.get(title(notebook))
    except (OSError, ValueError, KeyError, TypeError, AttributeError, IndexError) as error:  # NotJSONError: ValueError
        refuse(f"{str(path)!r} is not a notebook that can be read ({type(error).__name__}: {error})")
    if checks is None:
        refuse(f"{str(path)!r} is not one of the course notebooks (its title is {title(notebook)!r})")
    mark = f"@@grade-{secrets.token_hex(8)}"
    cells, placed, graders = [], set(), {}
    for cell in notebook.cells:
        cells.append(cell)
        marker = cell.source.splitlines()[0].strip() if cell.cell_type == "code" and cell.source else ""
        if marker.startswith(ANSWER) and marker not in placed:
            placed.add(marker)
            for answer, part, source in checks:
                if answer == marker:
                    graders[part] = grader_cell(mark, source)
                    cells.append(graders[part])
    notebook.cells = cells
    before = {name: os.environ.get(name) for name in ("REST_NOTEBOOK_BUDGET", "REST_NOTEBOOK_FIGURES")}
    with tempfile.TemporaryDirectory(prefix="grade_figures_") as figures:
        os.environ["REST_NOTEBOOK_BUDGET"] = budget  # the kernel inherits this process's environment
        os.environ["REST_NOTEBOOK_FIGURES"] = figures  # a student's figures never replace notebooks/figures/
        try:
            NotebookClient(notebook, timeout=CELL_TIMEOUT_S, kernel_name="python3", allow_errors=True,
                           resources={"metadata": {"path": str(HERE)}}).execute()
        finally:
            for name, value in before.items():
                if value is None:
                    os.environ.pop(name, None)
                else:
                    os.environ[name] = value
    verdicts = {}  # part -> (right, what the check said), from the grader's own cells only
    for part, cell in graders.items():
        lines = [line for output in cell.get("outputs", []) for line in output.get("text", "").splitlines()
                 if line.startswith(mark + " ")]
        if lines:
            verdict, _, why = lines[-1][len(mark) + 1:].partition(" ")
            verdicts[part] = (verdict == "ok", why)
    return [(part, int(verdicts.get(part, (False, ""))[0]),
             verdicts.get(part, (False, "not run: no answer cell, or the run stopped"))[1]) for _, part, _ in checks]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("notebook", type=Path, help="the student's .ipynb")
    parser.add_argument("--budget", choices=("small", "full"), default="small",
                        help="REST_NOTEBOOK_BUDGET for the run (small: what the tests use, minutes at most)")
    args = parser.parse_args()
    marks = grade(args.notebook, args.budget)
    exercises = {}
    for part, mark, why in marks:
        exercises.setdefault(part.rstrip("abcdefgh"), []).append((part, mark, why))
    print(f"{args.notebook.name} (REST_NOTEBOOK_BUDGET={args.budget})")
    for exercise, parts in exercises.items():
        detail = ", ".join(f"{part} {'ok' if mark else 'wrong'}" for part, mark, _ in parts)
        print(f"exercise {exercise}: {sum(mark for _, mark, _ in parts)}/{len(parts)}  ({detail})")
        for part, mark, why in parts:
            if not mark and why:
                print(f"    {part}: {why}")
    print(f"total: {sum(mark for _, mark, _ in marks)}/{len(marks)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
