"""Run folders and the guard rails of rest.py's command line: the valid range of every value, a run folder locked
by the process that uses it, files written atomically, the checks of a checkpoint file, of a diverged training,
and of --resume / --eval given values they would ignore. rest.py imports this; nothing here is the algorithm."""

import contextlib
import dataclasses
import errno
import hashlib
import io
import fcntl
import json
import math
import os
import random
import shutil
import sys
import typing
import zipfile
from pathlib import Path

import numpy as np
import torch
import tyro


# rest.py and the project's modules it trains with (studies/variants.py: the HalfCheetah study's robots): an edit to
# any of them may change what a seed trains to
TRAINING_CODE = ("rest.py", "runs.py", "mazes.py", "gridworld.py", "robots.py", "code_paths.py", "studies/variants.py")


def git_blob(path):
    """A file's git blob id (what `git hash-object` prints)."""
    with open(path, "rb") as f:
        source = f.read()
    return hashlib.sha1(b"blob %d\0" % len(source) + source).hexdigest()


def training_code(root=os.path.dirname(os.path.abspath(__file__)), extra=()):
    """Which code a run was trained with: one id of the git blobs of TRAINING_CODE (and of `extra`, a study's own
    files that its runs execute) in the tree `root`, so that a change to any of those files gives another id (a file
    the tree lacks counts as its name alone)."""
    lines = [f"{name} {git_blob(os.path.join(root, name)) if os.path.isfile(os.path.join(root, name)) else '-'}\n"
             for name in (*TRAINING_CODE, *extra)]
    return hashlib.sha1("".join(lines).encode()).hexdigest()


def unset(default, metavar):
    """--help for a flag left unset (None) by default: what that default is."""
    return tyro.conf.arg(metavar=metavar, help_behavior_hint=f"(default: {default})")


def parse(make_args, argv, **options):
    """tyro's parse of the command line (options: tyro.cli's), with a parse error (a value of the wrong type, an
    unknown flag) as one line, the message of tyro's error box, and exit status 2; --help as tyro prints it."""
    if "-h" in argv or "--help" in argv:
        return tyro.cli(make_args, args=argv, **options)
    captured = io.StringIO()
    try:
        with contextlib.redirect_stderr(captured), contextlib.redirect_stdout(captured):
            return tyro.cli(make_args, args=argv, **options)
    except SystemExit as error:
        if error.code == 0:
            raise
        lines = [line.strip(" │╭╮╰╯─-|+") for line in captured.getvalue().splitlines()]
        parts = [i for i, line in enumerate(lines) if not line or line.startswith(("Argument helptext", "For full"))]
        message = " ".join(line for line in lines[2:next((i for i in parts if i > 2), len(lines))] if line)
        fail(message or f"cannot parse the command line {' '.join(argv)!r} (--help lists every flag)")


def fail(message):
    """One clear line and exit status 2, as for any bad command-line value, named by the script that was run."""
    program = os.path.basename(sys.argv[0]) if sys.argv and sys.argv[0].endswith(".py") else "rest.py"
    print(f"{program}: error: {message}", file=sys.stderr)
    sys.exit(2)


def flag(name):
    return "--" + name.replace("_", "-")


# The valid range of every number, checked before anything runs: (low, high, whether low itself is
# allowed). The sizes' upper bounds are generous: they refuse a typo (a few zeros too many) before
# it becomes an out-of-memory error or a hang; NaN and infinity are outside every range.
RANGES = dict(
    alpha=(0, 1e6, False), rnd_frequency=(0, 1e4, False), learning_rate=(0, 1, False),
    model_learning_rate=(0, 1, False), actor_init_std=(0, 1e3, False), gamma=(0, 1, True),
    gae_lambda=(0, 1, True), clip_coef=(0, 10, False), ent_coef=(0, 1e3, True), vf_coef=(0, 1e3, True),
    max_grad_norm=(0, 1e6, False),
    seed=(0, 2**32 - 1, True), num_skills=(2, 1000, True), epochs_per_skill=(1, 10**6, True),
    total_timesteps=(1, 10**12, True), num_envs=(1, 4096, True), num_steps=(1, 10**6, True),
    num_minibatches=(1, 10**6, True), update_epochs=(1, 10**4, True), model_steps=(1, 10**5, True),
    hidden=(1, 4096, True), model_hidden=(1, 4096, True), rnd_output_dim=(1, 4096, True),
    eval_every_rounds=(1, 10**9, True), eval_rollouts=(1, 1000, True), eval_repeats=(1, 100, True),
    bins=(1, 200, True), init_skill=(0, 999, True))
MAX_ROLLOUT = 2**22  # samples in one rollout (num_envs x num_steps)
MAX_WEIGHTS = 2**28  # weights of the N skills' networks, and of their N RND predictors
# a checkpoint file's bytes, its contents as stored: networks of MAX_WEIGHTS each, with Adam's two moments, fit in it
MAX_CHECKPOINT_BYTES = 48 * MAX_WEIGHTS


def check_values(args, fixed=()):
    """Refuse, with one line naming it, a number outside RANGES, a rollout or networks too large, a budget too small,
    an empty run folder. `fixed`: the values an algorithm sets itself (PPO's one skill), not the user."""
    for key in ("eval", "resume", "init_from"):
        if getattr(args, key) == "":
            fail(f"{flag(key)} needs a run folder, got ''")
    for key, (low, high, low_allowed) in RANGES.items():
        value = getattr(args, key)
        if not ((low <= value if low_allowed else low < value) and value <= high or key in fixed):
            fail(f"{flag(key)} must be in {'[' if low_allowed else '('}{low}, {high}], got {value}")
    batch = args.num_envs * args.num_steps
    if not args.num_minibatches <= batch <= MAX_ROLLOUT:
        fail(f"--num-envs x --num-steps is {batch} samples per rollout; it must be at most {MAX_ROLLOUT} and "
             f"at least --num-minibatches {args.num_minibatches}")
    for key in ("hidden", "model_hidden"):
        if args.num_skills * getattr(args, key) ** 2 > MAX_WEIGHTS:
            fail(f"--num-skills {args.num_skills} x {flag(key)} {getattr(args, key)} squared is more than "
                 f"{MAX_WEIGHTS} network weights")
    if args.total_timesteps < (args.num_skills + 1) * batch:
        fail(f"--total-timesteps {args.total_timesteps} is below one rollout per skill plus one "
             f"PPO iteration: {(args.num_skills + 1) * batch}")


def check_init_from(args, saved):
    """Refuse, before the run folder is made, an --init-from run (its Args: saved) whose skill --init-skill cannot
    start this run."""
    if saved.env_id != args.env_id or args.init_skill >= saved.num_skills or saved.hidden != args.hidden:
        fail(f"--init-from {args.init_from} is a {saved.env_id} run of {saved.num_skills} skills, --hidden "
             f"{saved.hidden}: --env-id {args.env_id} --init-skill {args.init_skill} --hidden {args.hidden} "
             "does not fit it")


def skill_to_start_from(skills, init_skill, num_skills, shared, fresh):
    """--init-from: the state of a one-skill run's network from skill `init_skill` of a saved run's `skills`: its
    policy, value and observation normaliser; the return statistics are `fresh`'s (the reward is a new one). A shared
    network's one-hot skill input, normalised, is a constant: it is folded into the first layers' biases, the same
    function of the state."""
    state = {k: v.clone() for k, v in skills[0 if shared else init_skill].state_dict().items()
             if not k.startswith("return_rms")}
    if shared:
        n = state["obs_rms.mean"].shape[0] - num_skills  # the state's dimensions, then the one-hot z
        z = torch.nn.functional.one_hot(torch.tensor(init_skill), num_skills).float()
        constant = skills[0].obs_rms.normalize(torch.cat([torch.zeros(n), z]))[n:]
        for net in ("actor", "critic"):
            state[f"{net}.0.bias"] += state[f"{net}.0.weight"][:, n:] @ constant
            state[f"{net}.0.weight"] = state[f"{net}.0.weight"][:, :n]
        state["obs_rms.mean"], state["obs_rms.var"] = state["obs_rms.mean"][:n], state["obs_rms.var"][:n]
    state.update({k: v for k, v in fresh.state_dict().items() if k.startswith("return_rms")})
    return state


def check_finite(stats, trained, where, run_dir):
    """Stop at a non-finite loss, or parameter of a network that just trained, before it acts again or reaches a
    checkpoint: the last good checkpoint is kept."""
    diverged = [key for key, value in stats.items() if not math.isfinite(value) and key != "episodic_return"]
    if not all(torch.isfinite(p).all() for module in trained for p in module.parameters()):
        diverged.append("a parameter")
    if diverged:
        fail(f"training diverged in {where}: {', '.join(diverged)} is not finite; "
             f"{os.path.join(run_dir, 'checkpoint.pt')!r} keeps the last good state (try smaller learning rates)")


def write_atomically(path, write):
    """write(file) into a temporary file, then rename it: a kill mid-write never leaves a partial file, and a write
    that fails (a full disk) removes its temporary file, keeps the previous file and stops with one line."""
    try:
        with open(path + ".tmp", "wb") as f:
            write(f)
        os.replace(path + ".tmp", path)
    except (OSError, RuntimeError) as error:  # torch.save reports a failed write as a RuntimeError
        if os.path.exists(path + ".tmp"):
            os.remove(path + ".tmp")
        free = shutil.disk_usage(os.path.dirname(path) or ".").free
        full = getattr(error, "errno", None) == errno.ENOSPC or free < 2**20
        fail(f"cannot write {path!r}: {'no space left on its disk' if full else str(error).splitlines()[0]}; "
             "the run folder keeps its previous files")


def write_checkpoint(run_dir, args, modules, optimizers, progress):
    """run_dir/checkpoint.pt, atomically: the arguments as a dict, the modules' and optimisers' state, the progress
    and the random states of torch, numpy and Python, as tensors and plain data only (numbers, strings, lists,
    tuples, dicts), so that load_checkpoint reads it without unpickling any object: a file never runs code."""
    numpy_state = np.random.get_state()  # its MT19937 keys as a tensor
    payload = dict(args=args, modules=[m.state_dict() for m in modules],
                   optimizers=[o.state_dict() for o in optimizers],
                   progress={k: torch.from_numpy(v) if isinstance(v, np.ndarray) else v for k, v in progress.items()},
                   rng=dict(torch=torch.get_rng_state(), python=random.getstate(), numpy=[
                       numpy_state[0], torch.from_numpy(numpy_state[1].astype(np.int64)), *numpy_state[2:]]))
    write_atomically(os.path.join(run_dir, "checkpoint.pt"), lambda f: torch.save(payload, f))


def training_seconds(run_dir):
    """Seconds of training of the run in run_dir, resumes included, as its checkpoint counts them."""
    return read_checkpoint(run_dir)["progress"]["elapsed"]


def copy_for_evaluation(run_dir, target):
    """target/: run_dir's checkpoint without its optimiser states (all --eval and the notebooks need) and eval.json."""
    payload = dict(read_checkpoint(run_dir), optimizers=[])
    os.makedirs(target, exist_ok=True)
    write_atomically(os.path.join(target, "checkpoint.pt"), lambda f: torch.save(payload, f))
    shutil.copy(os.path.join(run_dir, "eval.json"), os.path.join(target, "eval.json"))


def restore_checkpoint(run_dir, payload, training, modules, optimizers, progress, resume):
    """Load a checkpoint's modules and optimisers (none in an evaluation-only checkpoint), set training's progress
    fields and, to resume, the random states; one line naming the problem where the file does not fit."""
    try:
        if len(payload["modules"]) != len(modules) or len(payload["optimizers"]) not in (0, len(optimizers)):
            raise ValueError("its number of networks does not match its arguments")
        for part, saved in zip(modules + optimizers, payload["modules"] + payload["optimizers"]):
            part.load_state_dict(saved)
        values = {key: payload["progress"][key] for key in progress}
        for key, value in values.items():
            kind = type(getattr(training, key))
            if kind is not np.ndarray and not of_type(value, kind):
                raise ValueError(f"its {key} is {value!r}")
            if kind is np.ndarray:
                values[key] = value.numpy().copy()
                if values[key].shape != getattr(training, key).shape:
                    raise ValueError(f"its {key} is {tuple(values[key].shape)}")
        if resume:  # only a resumed run takes over the saved random states; load_run leaves the caller's alone
            name, keys, *rest = payload["rng"]["numpy"]
            torch.set_rng_state(payload["rng"]["torch"])
            np.random.set_state((name, keys.numpy().astype(np.uint32), *rest))
            random.setstate(payload["rng"]["python"])
    except (ValueError, RuntimeError, KeyError, TypeError, AttributeError, IndexError, OverflowError) as error:
        fail(f"the checkpoint in {run_dir!r} does not fit the networks of its own arguments "
             f"({str(error).splitlines()[0]})")
    for key, value in values.items():
        setattr(training, key, value)


def write_evaluation(run_dir, result, history):
    """eval.json; with history (training's evaluations), also one JSON line in eval_history.jsonl: the metrics
    against env steps, where a resumed run's evaluation of the same steps replaces the earlier one."""
    text = json.dumps(result, indent=2, allow_nan=False).encode()  # NaN would not even be valid JSON
    write_atomically(os.path.join(run_dir, "eval.json"), lambda f: f.write(text))
    if history:
        path = os.path.join(run_dir, "eval_history.jsonl")
        try:
            lines = [line for line in (open(path).read().splitlines() if os.path.exists(path) else [])
                     if json.loads(line)["env_steps"] < result["env_steps"]]
        except (ValueError, KeyError, TypeError) as error:  # not what rest.py writes there
            fail(f"{path!r} is not a run's evaluation history ({type(error).__name__}: {error}); move it away")
        lines.append(json.dumps(result, allow_nan=False))
        write_atomically(path, lambda f: f.write("".join(line + "\n" for line in lines).encode()))


def run_folder(runs_dir, run_name):
    parts = run_name.replace("\\", "/").split("/")
    if os.path.isabs(run_name) or {"", ".", ".."} & set(parts) or not all(part.strip() for part in parts):
        fail(f"--run-name must name a folder under --runs-dir (not empty, no '.' or '..', not absolute), "
             f"got {run_name!r}")
    if not run_name.isprintable() or max(len(part.encode()) for part in parts) > 255:
        fail(f"--run-name must be printable characters (no newline, tab or other control character), at most 255 "
             f"bytes a folder, got {run_name[:80]!r}" + ("..." if len(run_name) > 80 else ""))
    above = [str(folder) for folder in reversed(Path(runs_dir).resolve().parents)]  # the folders --runs-dir is in
    outer = next((folder for folder in above + [os.path.join(runs_dir, *parts[:k]) for k in range(len(parts))]
                  if holds_run(folder)), None)  # --runs-dir itself too
    if outer:
        fail(f"--run-name {run_name!r} is inside the run {outer!r}, which --overwrite would delete; pick another")
    return os.path.join(runs_dir, run_name)


def holds_run(folder):
    return any(os.path.exists(os.path.join(folder, name)) for name in ("checkpoint.pt", "eval.json"))


def open_run_folder(run_dir, new_run, overwrite):
    """Create (or open) the run folder and lock it for this process: the lock goes with the process,
    however it ends. A new run refuses a folder that holds a run unless told to overwrite it."""
    try:
        os.makedirs(run_dir, exist_ok=True)
        if not os.access(run_dir, os.W_OK):
            raise PermissionError(13, "it is read-only")
        lock = os.open(run_dir, os.O_RDONLY)
    except OSError as error:
        fail(f"cannot write the run folder {run_dir!r} ({error.strerror or type(error).__name__})")
    try:
        fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(lock)
        fail(f"{run_dir!r} is in use by another rest.py process; wait for it, or pick another --run-name")
    for name in os.listdir(run_dir):  # what a killed process was writing: never read, the lock says it is ours now
        if name.endswith(".tmp"):
            os.remove(os.path.join(run_dir, name))
    if new_run and holds_run(run_dir):
        inner = next((root for root, _, _ in os.walk(run_dir) if root != run_dir and holds_run(root)), None)
        if not overwrite or inner:
            os.close(lock)
            fail(f"--overwrite would delete the run in {inner!r} too; move it out first" if inner else
                 f"{run_dir!r} already holds a run: --resume {run_dir} to continue it, or give a new --run-name, "
                 "or --overwrite to replace it")
        for name in os.listdir(run_dir):
            path = os.path.join(run_dir, name)
            shutil.rmtree(path) if os.path.isdir(path) else os.remove(path)
    return lock


# Flags that change nothing of a saved run, only what this command does with it; with --eval, the
# evaluation's own settings may change too (eval.json then records them).
COMMAND_FLAGS = ("eval", "resume", "cuda", "capture_video")
EVALUATION_FLAGS = ("eval_rollouts", "eval_repeats", "bins")


def typed_flags(argv, names):
    """The fields among `names` that a command line names (--flag-name VALUE, --flag-name=VALUE, --no-flag-name)."""
    typed = {word[2:].split("=")[0].replace("-", "_") for word in argv if word.startswith("--")}
    return {name if name in names else name.removeprefix("no_") for name in typed}


def saved_run(args, given, progress):
    """--resume / --eval: the saved run's Args with this command's own flags, its checkpoint, and the evaluation
    settings that --eval changes. Any other flag given here (`given`: the fields named on the command line; None:
    those that differ from the defaults) would be silently ignored, so it is refused."""
    if args.eval and args.resume:
        fail("--eval and --resume are two different commands; give one")
    run_dir = args.eval or args.resume
    saved, payload = load_checkpoint(run_dir, type(args), progress)
    if args.resume and not payload["optimizers"]:
        fail(f"{run_dir!r} holds an evaluation-only checkpoint (no optimiser state): --eval it, or train anew")
    defaults, allowed = type(args)(), COMMAND_FLAGS + (EVALUATION_FLAGS if args.eval else ())
    if given is None:
        given = {f.name for f in dataclasses.fields(args) if getattr(args, f.name) != getattr(defaults, f.name)}
    ignored = [f"{flag(name)} {getattr(args, name)}" for name in sorted(set(given) - set(allowed))]
    if ignored:
        fail(f"{'--eval' if args.eval else '--resume'} takes every value from the saved run; "
             f"not used: {', '.join(ignored)}")
    overrides = {key: getattr(args, key) for key in sorted(set(given) & set(allowed) - set(COMMAND_FLAGS))
                 if getattr(args, key) != getattr(saved, key)}
    args = dataclasses.replace(saved, **{key: getattr(args, key) for key in COMMAND_FLAGS}, **overrides)
    return args, payload, overrides


def read_checkpoint(run_dir):
    """The contents of run_dir's checkpoint.pt, read as tensors and plain data only (the one reader of checkpoint
    files: loading one never runs code from it); one line naming the problem if it cannot be read."""
    path = os.path.join(run_dir, "checkpoint.pt")
    if os.path.exists(path) and not os.path.isfile(path):
        fail(f"{path!r} is not a regular file")
    if not os.path.isfile(path):
        fail(f"no checkpoint at {path!r}" + (" (the run ended before its first checkpoint: start it again "
                                             "with --overwrite)" if os.path.isdir(run_dir) else ""))
    try:  # torch stores every record as it is: a compressed one could unpack to far more memory than the file
        with zipfile.ZipFile(path) as archive:
            records = archive.infolist()
        stored = all(record.compress_type == zipfile.ZIP_STORED for record in records)
        size = sum(record.file_size for record in records)
    except (OSError, zipfile.BadZipFile, ValueError) as error:
        fail(f"{path!r} is not a rest.py checkpoint this version can read ({type(error).__name__})")
    if not stored:
        fail(f"{path!r} is not a rest.py checkpoint: it holds compressed records")
    if size > MAX_CHECKPOINT_BYTES:
        fail(f"{path!r} is not a rest.py checkpoint: its records hold {size} bytes, more than any run's")
    try:
        return torch.load(path, map_location="cpu", weights_only=True)
    except Exception as error:  # not a torch file, or one holding objects other than tensors and plain data
        fail(f"{path!r} is not a rest.py checkpoint this version can read ({type(error).__name__})")


def of_type(value, hint):
    """Whether a saved value has the type of its Args field (int, float, bool, str, dict, Optional, Literal)."""
    origin, choices = typing.get_origin(hint), typing.get_args(hint)
    if origin is typing.Literal:
        return value in choices
    if origin is typing.Union:
        return any(of_type(value, choice) for choice in choices)
    if hint is float:
        return type(value) in (float, int)
    return type(value) is (type(None) if hint is None else hint)


def load_checkpoint(run_dir, make_args, progress):
    """(the run's Args, the checkpoint's contents); one line naming the problem if it cannot be read."""
    payload, path = read_checkpoint(run_dir), os.path.join(run_dir, "checkpoint.pt")
    try:
        hints = typing.get_type_hints(make_args)
        wrong = [key for key, value in payload["args"].items() if key in hints and not of_type(value, hints[key])]
        if wrong:
            hint = hints[wrong[0]]
            fail(f"{path!r} is not a rest.py checkpoint: its {wrong[0]} {payload['args'][wrong[0]]!r} is not of the "
                 f"type {hint.__name__ if isinstance(hint, type) else str(hint).replace('typing.', '')}")
        args = make_args(**payload["args"])
        missing = [key for key in ("modules", "optimizers", "progress", "rng") if key not in payload]
        missing += [f"{part}.{key}" for part, keys in (("progress", progress), ("rng", ("torch", "numpy", "python")))
                    for key in keys if key not in payload.get(part, {})]
    except Exception as error:  # a file that is not ours, or from an incompatible version
        fail(f"{path!r} is not a rest.py checkpoint this version can read ({type(error).__name__})")
    if missing:
        fail(f"{path!r} is incomplete: it has no {', '.join(missing)}")
    return args, payload
