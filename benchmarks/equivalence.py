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
then reuse the other version's recorded runs as this version's own.
"""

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


def training_code(tree):
    """The training code id of a tree of the project, computed by that tree's own runs.training_code (so with its
    own list of training modules); None for a tree from before the ids."""
    ran = subprocess.run([sys.executable, "-c", "import runs; print(runs.training_code())"], cwd=tree,
                         capture_output=True, text=True)
    return ran.stdout.strip() if ran.returncode == 0 else None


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
        print(f"not recorded: {options.baseline}'s tree has no training code id (runs.training_code), so no recorded "
              "run can name it")
    elif options.record and exact:
        record = json.load(open(RECORD)) if os.path.exists(RECORD) else {"equivalent": []}
        record["equivalent"].append({"from": codes[1], "to": codes[0],
                                     "command": shlex.join(["python", "benchmarks/equivalence.py", *sys.argv[1:]]),
                                     "output": "\n".join(lines)})
        with open(RECORD, "w") as f:
            json.dump(record, f, indent=1)
            f.write("\n")
        print(f"recorded in {os.path.relpath(RECORD, ROOT)}")
    return exact


if __name__ == "__main__":
    sys.exit(0 if main(runs.parse(Options, sys.argv[1:], description=__doc__)) else 1)
