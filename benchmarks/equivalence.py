"""Does another version of rest.py train exactly the same networks as this one? Each run of a family is trained
twice from the same seed, once by this rest.py and once by the given git revision's (its own whole tree, so its
own runs.py and mazes.py), each in a process of its own, and every tensor of every network compared.

    python benchmarks/equivalence.py --baseline REVISION \\
        --flags="--env-id DoorMaze-v0 --algo diayn-i --total-timesteps 16000" \\
        --baseline-flags="--env-id DoorMaze-v0 --algo diayn --skill-nets independent --total-timesteps 16000"
    python benchmarks/equivalence.py --baseline REVISION --record --flags="..." --flags="..."  # several families

--flags="..." is given once per family; --baseline-flags (the same flags by default) says how the other version
spells the same run. Prints, per family and network (skills, then reward models), the largest difference of any of
its tensors relative to that tensor's largest magnitude, and whether the final evaluations' numbers agree. A change
that only reorganises the code gives exactly 0 everywhere; one that changes rounding gives float32-sized numbers
that grow over longer runs. With --record, where every family gives exactly 0, the result is appended to
benchmarks/equivalent.json as a link between the two versions' training code ids (runs.training_code): the studies
then reuse the other version's recorded runs as this version's own. A study whose runs also execute files of its own
(runner.Job's `code`: studies/downstream.py's jobs) records ids that include those files' blobs; for each such set of
files (study_files) whose blobs are the same in both trees, --record also links the two versions' ids with those
files, so that the study's recorded runs are reused too.
"""

import ast
import glob
import json
import os
import shlex
import subprocess
import sys
import tempfile
from dataclasses import dataclass, field

import torch
import tyro

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, ROOT)
import runs  # noqa: E402
from studies.plumbing.runner import flags_of, rest_flags  # noqa: E402
RECORD = os.path.join(ROOT, "benchmarks", "equivalent.json")

# One run in a child process: train with the version in argv[1] (its own command line), then save the
# checkpoint's networks, read by that version's own loader, as plain tensors to argv[2].
CHILD = """
import os, sys
folder, out = sys.argv[1], sys.argv[2]
sys.path.insert(0, folder)
sys.argv = [os.path.join(folder, "rest.py"), *sys.argv[3:]]
import rest  # first, as `python rest.py` (it fixes numpy's and torch's kernels before importing them)
import torch
args = rest.tyro.cli(rest.Args)
rest.main(args)
run_dir = os.path.join(args.runs_dir, args.run_name)
saved = rest.load_checkpoint(run_dir, rest.Args, rest.PROGRESS)[1]
torch.save([{key: value.clone() for key, value in module.items()} for module in saved["modules"]], out)
"""


@dataclass
class Options:
    baseline: str  # a git revision whose rest.py is compared with this one
    flags: tyro.conf.UseAppendAction[list[str]]  # one family's rest.py flags, quoted (--flags="..." once a family)
    baseline_flags: tyro.conf.UseAppendAction[list[str]] = field(default_factory=list)
    """the same run in the baseline's flags, once per --flags (default: the same flags)"""
    record: bool = False  # append an exact result to benchmarks/equivalent.json


METRICS = ("state_coverage", "mutual_information", "final_x", "x_coverage", "greedy_paths", "env_steps")


def training_code(tree, extra=()):
    """The training code id of a tree of the project (with a study's own files `extra`, as runs.training_code takes
    them), computed by that tree's own runs.training_code (so with its own list of training modules); None for a tree
    from before the ids (or before `extra`)."""
    call = f"runs.training_code(extra={tuple(extra)!r})" if extra else "runs.training_code()"
    ran = subprocess.run([sys.executable, "-c", f"import runs; print({call})"], cwd=tree, capture_output=True,
                         text=True)
    return ran.stdout.strip() if ran.returncode == 0 else None


def study_files(tree=ROOT):
    """Every set of a study's own files that joins its runs' training code ids: the literal `code=(...)` of each
    runner.Job(...) call in the tree's studies/ (studies/downstream.py's jobs: ("studies/downstream.py",))."""
    found = set()
    for path in sorted(glob.glob(os.path.join(tree, "studies", "**", "*.py"), recursive=True)):
        with open(path) as f:
            for node in ast.walk(ast.parse(f.read())):
                if isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", None)) == "Job":
                    found.update(tuple(ast.literal_eval(k.value)) for k in node.keywords
                                 if k.arg == "code" and isinstance(k.value, (ast.Tuple, ast.List)))
    return sorted(found)


def links(this, baseline, codes, command, output):
    """What --record appends: the link from the baseline tree's training code id to this tree's (codes: this id,
    the baseline's), then, for each set of a study's own files (study_files) whose blobs are the same in both trees,
    the link between the two trees' ids with those files (the same training code and the same study code: the same
    runs). Each link keeps the check's command and output."""
    made = [{"from": codes[1], "to": codes[0], "command": command, "output": output}]
    for extra in study_files(this):
        paths = [(os.path.join(this, name), os.path.join(baseline, name)) for name in extra]
        same = all(os.path.isfile(a) and os.path.isfile(b) and runs.git_blob(a) == runs.git_blob(b) for a, b in paths)
        ids = training_code(this, extra), training_code(baseline, extra)
        if same and None not in ids:
            made.append({"from": ids[1], "to": ids[0], "extra": list(extra), "command": command, "output": output})
    return made


def train(folder, flags, work):
    """The networks (a list of state dicts) and eval.json of one run of the rest.py in `folder`."""
    runs, out = os.path.join(work, "runs"), os.path.join(work, "modules.pt")
    command = [sys.executable, "-c", CHILD, folder, out, *shlex.split(flags), "--runs-dir", runs,
               "--run-name", "run", "--eval-every-rounds", "1000000"]
    ran = subprocess.run(command, capture_output=True, text=True, env={**os.environ, "PYTHONHASHSEED": "0"})
    if ran.returncode:
        sys.exit(f"{ran.stderr[-2000:]}\nequivalence.py: error: the run {flags!r} of {folder} failed (above)")
    with open(os.path.join(runs, "run", "eval.json")) as f:
        evaluation = json.load(f)
    return torch.load(out, weights_only=True), {key: evaluation[key] for key in METRICS if key in evaluation}


def compare(this, baseline):
    """Per network, (the largest relative difference over its tensors, that tensor's name)."""
    rows = []
    for a, b in zip(this, baseline):
        relative = {key: float((value.double() - b[key].double()).abs().max()
                               / value.double().abs().max().clamp(min=1e-12)) for key, value in a.items()}
        key = max(relative, key=relative.get)
        rows.append((relative[key], key))
    return rows


def main(options):
    baseline_flags = options.baseline_flags or options.flags
    if len(baseline_flags) != len(options.flags):
        runs.fail("give --baseline-flags once per --flags, or not at all")
    for flags, old_flags in zip(options.flags, baseline_flags):  # before any training: a bad one in one line
        rest_flags(flags, "--flags")
        flags_of(old_flags, "--baseline-flags")  # its values are the baseline's rest.py's
    known = subprocess.run(["git", "-C", ROOT, "rev-parse", "--verify", "--quiet", f"{options.baseline}^{{commit}}"],
                           capture_output=True)
    if known.returncode != 0:
        runs.fail(f"--baseline {options.baseline!r} names no commit of this repository")
    with tempfile.TemporaryDirectory() as work:
        tree = os.path.join(work, "baseline")
        os.makedirs(tree)
        archive = subprocess.run(["git", "-C", ROOT, "archive", options.baseline], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", tree], input=archive.stdout, check=True)
        codes = training_code(ROOT), training_code(tree)
        lines, exact = [f"this training code ({codes[0][:8]}) against {options.baseline}'s ({str(codes[1])[:8]}); per "
                        "network, the largest max |this - baseline| / max |this| over its tensors:"], True
        for family, (flags, old_flags) in enumerate(zip(options.flags, baseline_flags)):
            (this, this_eval), (baseline, baseline_eval) = (
                train(folder, f, os.path.join(work, f"{family}-{side}")) for side, folder, f in
                (("this", ROOT, flags), ("baseline", tree, old_flags)))
            rows = compare(this, baseline) if len(this) == len(baseline) else []
            same = bool(rows) and all(difference == 0 for difference, _ in rows) and this_eval == baseline_eval
            exact &= same
            lines.append(f"{flags}  (baseline: {old_flags})" if old_flags != flags else flags)
            lines += [f"  network {k:<3} {difference:10.3g}  ({key})" for k, (difference, key) in enumerate(rows)]
            lines.append(f"  {len(this)} networks against {len(baseline)}; evaluation "
                         f"{'identical' if this_eval == baseline_eval else 'differs'}: {json.dumps(this_eval)[:200]}")
            lines.append(f"  largest relative difference {max((d for d, _ in rows), default=float('nan')):.3g}")
            print("\n".join(lines[-len(rows) - 3:]), flush=True)
        lines.append("every family exactly equal" if exact else "NOT equal")
        print(lines[-1])
        if options.record and exact and None in codes:
            print(f"not recorded: {options.baseline}'s tree has no training code id (runs.training_code), so no "
                  "recorded run can name it")
        elif options.record and exact:  # while the baseline's tree is there: links compares its study files
            made = links(ROOT, tree, codes, shlex.join(["python", "benchmarks/equivalence.py", *sys.argv[1:]]),
                         "\n".join(lines))
            record = json.load(open(RECORD)) if os.path.exists(RECORD) else {"equivalent": []}
            record["equivalent"] += made
            with open(RECORD, "w") as f:
                json.dump(record, f, indent=1)
                f.write("\n")
            print(f"recorded in {os.path.relpath(RECORD, ROOT)}: " + ", ".join(
                f"{link['from'][:8]} -> {link['to'][:8]}" + "".join(f" with {name}" for name in link.get("extra", []))
                for link in made))
    return exact


if __name__ == "__main__":
    sys.exit(0 if main(runs.parse(Options, sys.argv[1:], description=__doc__)) else 1)
