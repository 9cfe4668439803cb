"""What every study needs, so that a study declares only what is its own; studies/README.md says what it guarantees.

A study is a list of jobs, each one training run: `python rest.py ...` (or another script) in its own process and its
own run folder. The runner trains them, `--workers` at a time or as tasks on a Ray cluster (`--ray-address`,
studies/plumbing/cluster.py), prints each job's status line as it ends, names every failed one, and records each
finished run in the study's results file at once, under the file's lock.
"""

import contextlib
import dataclasses
import fcntl
import hashlib
import json
import os
import shlex
import shutil
import stat
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))
from runs import parse, training_code, write_atomically  # noqa: E402

STARTED = "study_command.json"  # in a run folder: the command that started the run, and its training code id
FINISHED = "finished.json"  # in a run folder: written once its command exited 0 (code id, seconds, resumed)
EQUIVALENT = ROOT / "benchmarks" / "equivalent.json"
RUNNER_FLAGS = ("resume", "eval", "overwrite")  # rest.py's flags of what to do with a run folder: the runner's
MAX_JSON_BYTES = 2**28  # a results file or a run folder's JSON file: the largest results file is under 1 MB


@dataclass
class Options:
    """The flags every study has (a study's Args inherits them)."""
    workers: int = 2
    """runs at once, one process per core"""
    skip_existing: bool = False
    """reuse the runs of these settings in the results file that this training code trained (rest.py and the
    modules it trains with, runs.training_code; or code declared equivalent in benchmarks/equivalent.json), also
    from a fresh clone without run folders; a run a stopped study left unfinished goes on from its last
    checkpoint; other runs start afresh"""
    ray_address: Optional[str] = None
    """run every run as a task on this Ray cluster (its head's host:port, or auto) instead of --workers local
    processes; the run folders, results and figures are those of a local study (docs/cluster.md)"""
    ray_node_ip: Optional[str] = None
    """this machine's address in the Ray cluster, where Ray cannot tell it (several interfaces, loopback)"""
    ray_cpus_per_run: int = 1
    """CPUs each run's Ray task asks for; a run with --cuda asks for a GPU"""


@dataclass
class Job:
    """One run of a study."""
    name: str
    """how status lines and failures name it: "DoorMaze rest seed 1" """
    spec: dict
    """how the results file's `failed` lists it"""
    key: dict
    """the entry fields that make a recorded entry this run"""
    run_dir: str
    command: list
    """the script and its flags (rest.py or studies/variants.py); the runner starts it with this Python"""
    code: tuple = ()
    """the study's own files that the command runs besides the training code (studies/downstream.py for its
    --one-run jobs): their blobs join the run's training code id, so an edit to them trains it again"""


@dataclass
class Study:
    """What a study declares besides its jobs."""
    name: str
    """its script's name in studies/, without .py: the results file's command and the study's lines say it"""
    results: str
    """its results file"""
    entry: Callable
    """entry(job, finished) -> the results file's entry of a finished run (finished: its finished.json)"""
    report: Callable
    """report(entries, previous, **extra) -> the results file's content, every entry in it (the runner adds the
    study's command and the training code ids of the entries); previous: the file as it was"""
    status: Callable
    """status(entry) -> what a finished run's status line says"""
    reusable: Callable = lambda job, entry: True
    """whether a recorded entry of this run may be reused beyond its key and its training code (locomotion: its
    shipped checkpoint is there)"""
    recorded: Callable = lambda entry: True
    """which entries of the file this study reads (an older study's entries lacking a field: dropped)"""
    listed: Callable = lambda report: report.get("runs", [])
    """the entries of the results file's content (downstream: the values of its `entries`)"""
    before: Callable = lambda job: True
    """before(job) -> whether the job can train, once what it needs is there (downstream: the run of its skills)"""


# ----------------------------------------------------------------------------- which code trained a run
def trained_by_this_code(code, extra=()):
    """Whether a run of training code `code` (runs.training_code: rest.py and the modules it trains with, and the
    `extra` files of its job) has the numbers this code would train: the same id, or one from which
    benchmarks/equivalent.json's from -> to links (each a recorded equivalence check) reach this one."""
    links = json.loads(EQUIVALENT.read_text())["equivalent"] if EQUIVALENT.is_file() else []
    seen, current = set(), training_code(extra=extra)
    while code not in seen:
        if code == current:
            return True
        seen.add(code)
        code = next((link["to"] for link in links if link["from"] == code), None)
    return False


# ----------------------------------------------------------------------------- the results file
_held, _writing = {}, threading.RLock()  # results files this process holds; one write at a time in it


@contextlib.contextmanager
def holding(path):
    """Hold the results file `path` for this process: another study on it waits until this one ends (one line
    says so). The lock is a file in the system's temporary folder named by the file's absolute path (flock: it goes
    with the process, however it ends)."""
    where = os.path.abspath(path)
    if where in _held:  # this process holds it already: a study recording one of its runs
        yield
        return
    name = "rest-study-" + hashlib.sha1(where.encode()).hexdigest()[:16] + ".lock"
    lock = os.open(os.path.join(tempfile.gettempdir(), name), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(lock, 32, 0).decode(errors="replace").strip() or "?"
            print(f"{path} is being written by another study (pid {holder}); waiting for it to end", flush=True)
            fcntl.flock(lock, fcntl.LOCK_EX)
        os.ftruncate(lock, 0)
        os.pwrite(lock, str(os.getpid()).encode(), 0)
        _held[where] = lock
        yield
    finally:
        _held.pop(where, None)
        os.close(lock)


def read_results(path, script=None):
    """A results file's content ({} where there is none). A file that is not one exits with one line naming it and
    exit status 2 (`script`: the study's name for that line)."""
    if not os.path.lexists(path):
        return {}
    try:
        report = load_json(path)
        if isinstance(report, dict) and isinstance(report.get("runs", []), list):
            return report
        problem = "not a JSON object" if not isinstance(report, dict) else "its runs are not a list"
    except (OSError, ValueError) as error:
        problem = str(error)
    refuse(f"{script or Path(sys.argv[0]).name}: error: {path} is not a results file ({problem}); move it away or "
           "mend it, nothing was trained")


def cli(make_args, **options):
    """A study's command line parsed into its Args, a bad value refused in one line as rest.py refuses one; a list
    whose default has values (the seeds, the grid's values) given none is refused too, as it would drop a part."""
    args = parse(make_args, sys.argv[1:], **options)
    for field in dataclasses.fields(args):
        if isinstance(field.default, tuple) and field.default and getattr(args, field.name) == ():
            refuse(f"{Path(sys.argv[0]).name}: error: --{field.name.replace('_', '-')} needs at least one value")
    return args


def refuse(line):
    """A bad command-line value or input file: one line on stderr naming it, exit status 2, as rest.py refuses one."""
    print(line, file=sys.stderr)
    sys.exit(2)


def saved_entries(study):
    """The entries in the study's results file so far (each written as soon as its run finished)."""
    return [e for e in study.listed(read_results(study.results)) if study.recorded(e)]


def is_run(entry, job):
    return all(entry.get(name) == value for name, value in job.key.items())


def run_dir(study, place, algo, seed, rest_args=""):
    """A run's folder: runs/<study>/<place>/<algo>/<seed>; with further rest.py flags, <algo>+<their hash>."""
    folder = f"{algo}+{hashlib.sha1(rest_args.encode()).hexdigest()[:8]}" if rest_args else algo
    return os.path.join("runs", study, place, folder, str(seed))


def write(study, entries, previous, **extra):
    """The results file, atomically: study.report's content of `entries`, with `extra` (what a study's end adds)."""
    head = dict(command=" ".join(["python", f"studies/{study.name}.py", *sys.argv[1:]]),
                training_code_versions=sorted({e.get("training_code") for e in entries}, key=str))
    report = study.report(entries, previous, **extra)
    return write_json(study.results, {**head, **{key: value for key, value in report.items() if key not in head}})


def write_json(path, report):
    """Write a results file atomically (a killed study leaves the old one or the new one, never half of one)."""
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    text = json.dumps(report, indent=1, allow_nan=False).encode()
    write_atomically(path, lambda f: f.write(text))
    return report


def record(study, job, entry):
    """Add a finished run to the results file at once (a killed study keeps it), in place of any entry of the same
    run, and strike it from the file's failed runs; what another writer recorded stays."""
    with holding(study.results), _writing:
        previous = read_results(study.results)
        previous = dict(previous, failed=[f for f in previous.get("failed", []) if f != job.spec])
        write(study, [e for e in saved_entries(study) if not is_run(e, job)] + [entry], previous)


def finish(study, jobs, runs, **extra):
    """The study's end: the results file with this study's finished runs (run's) and the runs of
    other jobs recorded before (a failed job's older entry is not kept), with `extra`; its content. A warning where
    its entries were trained by several versions of the training code."""
    with holding(study.results), _writing:
        others = [e for e in saved_entries(study) if not any(is_run(e, job) for job in jobs)]
        report = write(study, others + [{k: v for k, v in r.items() if k != "reused"} for r in runs],
                       read_results(study.results), **extra)
    if len(report["training_code_versions"]) > 1:
        print(f"warning: the runs were trained by {len(report['training_code_versions'])} versions of the training "
              f"code (runs.training_code ids, None: not recorded): {report['training_code_versions']}", file=sys.stderr)
    return report


def conduct(study, jobs, options, extra=lambda runs: {}):
    """A study's training, holding its results file: every job trained or reused, then the file's end with the failed
    jobs and extra(runs). Returns the finished jobs' entries (runner.run's) and the file's content."""
    with holding(study.results):
        runs, failed = run(study, jobs, options)
        return runs, finish(study, jobs, runs, failed=failed, **extra(runs))


# ----------------------------------------------------------------------------- one run
def start_or_resume(command, run_dir, resume, code=()):
    """The command that trains the run in run_dir. With resume (a study's --skip-existing), where run_dir holds a
    checkpoint of a run started by this very command with this training code (a study stopped in the middle of it),
    `--resume run_dir`: rest.py goes on from its last checkpoint exactly as if it had not stopped. Otherwise
    run_dir is emptied and `command` starts afresh (STARTED records it); None where another process holds run_dir.
    The interpreter, command[0], may differ; `code`: the job's own files (Job.code)."""
    started = dict(command=command[1:], training_code=training_code(extra=code))
    path = os.path.join(run_dir, STARTED)
    if resume and os.path.isfile(os.path.join(run_dir, "checkpoint.pt")) and read_json(path) == started:
        return command[:2] + ["--resume", run_dir]
    if os.path.isdir(run_dir):
        folder = os.open(run_dir, os.O_RDONLY)
        try:
            fcntl.flock(folder, fcntl.LOCK_EX | fcntl.LOCK_NB)  # rest.py holds its run folder so while it runs
        except BlockingIOError:
            return None
        finally:
            os.close(folder)
    shutil.rmtree(run_dir, ignore_errors=True)
    os.makedirs(run_dir)
    with open(path, "w") as f:
        json.dump(started, f)
    return command


def load_json(path):
    """The JSON value of the regular file `path`, of at most MAX_JSON_BYTES; a ValueError saying why not (a FIFO or a
    device is never read, a file nested too deeply for Python's parser is refused)."""
    handle = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    try:
        info = os.fstat(handle)
        if not stat.S_ISREG(info.st_mode) or info.st_size > MAX_JSON_BYTES:
            raise ValueError("not a regular file" if not stat.S_ISREG(info.st_mode) else
                             f"{info.st_size} bytes, more than {MAX_JSON_BYTES}")
        with os.fdopen(handle, "rb", closefd=False) as f:
            text = f.read(MAX_JSON_BYTES + 1)
    finally:
        os.close(handle)
    try:
        return json.loads(text)
    except RecursionError:
        raise ValueError("nested too deeply") from None


def read_json(path):
    return load_json(path) if os.path.isfile(path) else None


def file_digest(path):
    """The sha1 of a file's bytes: which one of the files of its name a run was made from (a maze, a checkpoint)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha1").hexdigest()


def evaluation(run_dir):
    """A finished run's final evaluation: its eval.json."""
    return read_json(os.path.join(run_dir, "eval.json"))


def evaluation_rollouts(run, rollouts):
    """`rollouts` episodes of every skill of a finished run (a folder, or its (args, training, views)), their actions
    drawn as rest.py's evaluation draws them: its first evaluation's rollouts. Per skill a list of (T+1, obs) arrays."""
    import rest
    import torch
    args, training, views = rest.load_run(run) if isinstance(run, str) else run
    generator = torch.Generator().manual_seed(rest.seed_of(args, "evaluation actions"))
    return rest.rollout_skills(args, training, views, rollouts, generator)[0]


def entry_of(study, job, finished):
    """study.entry of a finished run, with the numerical code paths it ran on (its eval.json's `code_paths`)."""
    entry, result = study.entry(job, finished), evaluation(job.run_dir) or {}
    return dict(entry, code_paths=result["code_paths"]) if "code_paths" in result else entry


def finished_folder(job):
    """Its finished.json where the job's run folder holds a finished run of its command trained by this code."""
    started, finished = read_json(os.path.join(job.run_dir, STARTED)), read_json(os.path.join(job.run_dir, FINISHED))
    if started is None or finished is None or started["command"] != job.command:
        return None
    return finished if trained_by_this_code(started.get("training_code"), job.code) else None


def ended(study, job, code, seconds, resumed=False, recording=True):
    """The entry of a job whose command ended with exit status `code` (recorded at once unless not `recording`),
    or None (its log's end printed) where it failed."""
    if code != 0:
        with open(os.path.join(job.run_dir, "stdout.log")) as log:
            print(f"FAILED {job.name} (exit {code}):\n{log.read()[-3000:]}", flush=True)
        return None
    finished = dict(training_code=read_json(os.path.join(job.run_dir, STARTED))["training_code"], seconds=seconds,
                    **({"resumed": True} if resumed else {}))
    with open(os.path.join(job.run_dir, FINISHED), "w") as f:
        json.dump(finished, f)
    entry = entry_of(study, job, finished)
    if recording:
        record(study, job, entry)
    return entry


def start(study, job, resume):
    """start_or_resume for a job whose study.before holds, with this Python; None, and the job named as failed, where
    its folder is held."""
    if not study.before(job):
        return None
    command = start_or_resume([sys.executable, *job.command], job.run_dir, resume, job.code)
    if command is None:
        print(f"FAILED {job.name}: {job.run_dir} is in use by another process; left as it is", flush=True)
    return command


def train(study, job, resume, recording=True):
    """Train one job in a child process (one torch thread), its output added to its stdout.log: its entry (recorded
    unless not `recording`) or None."""
    started, command = time.time(), start(study, job, resume)
    if command is None:
        return None
    with open(os.path.join(job.run_dir, "stdout.log"), "a") as log:
        code = subprocess.run(command, stdout=log, stderr=subprocess.STDOUT,
                              env={**os.environ, "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}).returncode
    return ended(study, job, code, time.time() - started, "--resume" in command, recording)


def status_line(study, job, entry, took):
    return f"{job.name}: {'failed' if entry is None else study.status(entry)} ({took})\n"  # one write per line


# ----------------------------------------------------------------------------- the jobs
def reusable_entries(study, jobs, options):
    """Per job, with --skip-existing, its recorded entry or its finished run folder's entry (then recorded) where
    this code trained it; else None. Says in one line how many recorded runs are of other training code."""
    found, stale = [], 0
    saved = saved_entries(study) if options.skip_existing else []
    for job in jobs:
        entry = next((e for e in saved if is_run(e, job) and study.reusable(job, e)), None)
        if entry is not None and not trained_by_this_code(entry.get("training_code"), job.code):
            entry, stale = None, stale + 1
        finished = finished_folder(job) if entry is None and options.skip_existing else None
        if finished is not None:
            entry = entry_of(study, job, finished)
            record(study, job, entry)
        found.append(entry)
    if stale:
        print(f"{study.name}: {stale} recorded runs are of other training code; training them again", flush=True)
    return found


def flags_of(text, given="--rest-args"):
    """The flags a string of them gives (shell quoting), or one line saying why it gives none."""
    try:
        return shlex.split(text)
    except ValueError as error:
        refuse(f"{Path(sys.argv[0]).name}: error: {given} {text!r}: {error}")


def rest_flags(text, given):
    """flags_of(text), each value checked as this rest.py checks it (a benchmark's --flags), or one line naming it."""
    import rest
    flags = flags_of(text, given)
    rest.resolve_args(parse(rest.Args, flags))
    return flags


def check(study, jobs, options):
    """Refuse, in one line, a study whose runs cannot be right, before any starts: no runs, two runs in one folder (a
    value given twice), a further flag that sets what the study sets itself, a rest.py value out of its range."""
    script = f"{study.name}.py"
    if options.workers < 1 or options.ray_cpus_per_run < 1:
        refuse(f"{script}: error: --workers {options.workers} and --ray-cpus-per-run {options.ray_cpus_per_run} must "
               "be at least 1")
    if not jobs:
        refuse(f"{script}: error: no runs: a list of what to run (seeds, mazes, robots, algorithms) is empty")
    folders = [job.run_dir for job in jobs]
    twice = next((job for job in jobs if folders.count(job.run_dir) > 1), None)
    if twice is not None:
        refuse(f"{script}: error: {twice.name} is given twice (one run folder, {twice.run_dir}); give each value once")
    import rest
    for job in jobs:
        parts = Path(job.run_dir).parts
        if parts[:1] != ("runs",) or len(parts) < 2 or ".." in parts:  # the runner empties it before a run starts
            refuse(f"{script}: error: {job.name}'s run folder {job.run_dir!r} is not inside runs/")
        named = [word[2:].split("=")[0] for word in job.command[1:] if word.startswith("--")]
        again = next((name for name in named if named.count(name) > 1), None)
        if again:
            refuse(f"{script}: error: --{again} is set by the study itself; it cannot be given again in --rest-args")
        own = next((name for name in named if name in RUNNER_FLAGS), None)
        if own:
            refuse(f"{script}: error: --{own} in --rest-args: the runner starts and resumes the study's runs itself "
                   "(--skip-existing goes on from a stopped run's checkpoint)")
        if Path(job.command[0]).name == "rest.py":  # its values checked as rest.py checks them, in one line
            args = parse(rest.Args, job.command[1:])
            if os.path.normpath(os.path.join(args.runs_dir, args.run_name or "")) != os.path.normpath(job.run_dir):
                refuse(f"{script}: error: --runs-dir or --run-name in --rest-args: the study places its runs itself "
                       f"({job.name} in {job.run_dir})")
            rest.resolve_args(args)


def run(study, jobs, options):
    """Train or reuse every job, each job's status line printed as it ends. Returns the finished jobs' entries, in
    the jobs' order, each marked `reused` or not, and the failed jobs' specs."""
    check(study, jobs, options)
    read_results(study.results, f"{study.name}.py")  # a file that is not one stops the study before anything trains
    found = reusable_entries(study, jobs, options)
    for job, entry in zip(jobs, found):
        if entry is not None:
            print(status_line(study, job, entry, "reused"), end="", flush=True)
    fresh = [job for job, entry in zip(jobs, found) if entry is None]
    if options.ray_address is None:
        def one(job):
            started = time.time()
            entry = train(study, job, options.skip_existing)
            print(status_line(study, job, entry, f"{time.time() - started:.0f}s"), end="", flush=True)
            return entry
        with ThreadPoolExecutor(options.workers) as pool:
            trained = dict(zip(map(id, fresh), pool.map(one, fresh)))
    else:
        trained = on_ray(study, fresh, options)
    results = [(entry, True) if entry is not None else (trained[id(job)], False) for job, entry in zip(jobs, found)]
    return ([dict(entry, reused=reused) for entry, reused in results if entry is not None],
            [job.spec for job, (entry, _) in zip(jobs, results) if entry is None])


def on_ray(study, jobs, options):
    """--ray-address: every job a Ray task (studies/plumbing/cluster.py), started afresh, its files written back into
    its run folder; a run Ray lost is named and None."""
    from studies.plumbing import cluster
    commands = {id(job): start(study, job, False) for job in jobs}
    sent = [job for job in jobs if commands[id(job)] is not None]
    trained = {id(job): None for job in jobs}
    for index, code, node, seconds in cluster.run_on_ray([(job.run_dir, commands[id(job)]) for job in sent],
                                                         options.ray_address, options.ray_node_ip,
                                                         options.ray_cpus_per_run):
        job = sent[index]
        if code is None:
            print(f"LOST {job.name} on the Ray cluster: {node}", flush=True)
        trained[id(job)] = entry = None if code is None else ended(study, job, code, seconds)
        print(status_line(study, job, entry, f"{seconds:.0f}s" + ("" if code is None else f" on {node}")), end="",
              flush=True)
    return trained


def where(options):
    """Where the runs go, for a study's first and last lines."""
    return f"on the Ray cluster at {options.ray_address}" if options.ray_address else f"{options.workers} at a time"


def exit_if_failed(failed):
    """A study's last line where runs failed: their specs, and exit status 1."""
    if failed:
        print(f"{len(failed)} runs failed: {failed}", file=sys.stderr)
        sys.exit(1)
