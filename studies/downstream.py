"""Goal reaching with frozen skills, the use skill discovery is for: a controller that picks among the N skills of a
finished rest.py run (ReST, DIAYN, DADS, ...) against flat PPO and against the same controller over untrained skills,
at one env-step budget, in the mazes.

    python studies/downstream.py --runs rest=runs/navigation/9RoomMaze/rest/{seed} \\
        diayn=runs/navigation/9RoomMaze/diayn/{seed}       # {seed}: controller seed s uses the run of seed s
    python studies/downstream.py --runs rest=runs/navigation/4RoomMaze/rest/1 --seeds 1 2 3 4 5
    python studies/downstream.py --mazes 9RoomMaze 4RoomMaze --navigation rest diayn diayn-i dads-i rest-parallel
                                                            # the navigation study's runs (trained where missing)
    python studies/downstream.py --mazes 9RoomMaze          # the baselines only: untrained skills, flat PPO
    python studies/downstream.py --runs ... --skip-existing # go on with a killed study

The task: the point mass starts at the maze's start, at rest; each episode draws its goal uniformly among the
centres of the reachable cells of the 10 x 10 metric grid (mazes.reachable_cells); the reward is 1 and the episode
ends when, after a step, the mass is within RADIUS of the goal; otherwise the reward is 0. Every method sees
(x, y, vx, vy, goal x, goal y) and learns with rest.py's PPO (rest.Skill, rest.act, rest.ppo_iteration,
the settings of rest.PRESETS["maze"]):
    <name>     a controller whose action k runs skill k of the run given as --runs <name>=<folder>
    untrained  the same controller over a fresh rest.new_training_state's skills: N copies of one random policy
    flat       PPO on the maze's own actions
and, without any learning, for every source of skills: a goal counts as reached when one of the N rollouts (one per
skill, drawn as rest.py's evaluation draws them) passes within RADIUS of it.

Choices the task leaves open:
1. RADIUS = 0.05, half a cell of the metric grid.
2. The time limit is the maze's horizon (DoorMaze and 4RoomMaze 50 steps, 9RoomMaze 100): the length of the
   episodes the skills were trained on, and of the zero-learning rollouts.
3. K = 10 (--k): a controller action runs its skill for K env steps, or until the episode ends; every env step counts.
4. The controller's reward is the env's rewards summed over its K steps, undiscounted (it is 1 at most once, at an
   episode's end); the controller discounts by rest.py's gamma per decision, flat PPO per env step.
5. Budget (--total-timesteps, 300,000 env steps): an iteration starts while fewer steps were taken, so the last one
   may pass it by less than one iteration; each entry records the steps it took.
6. Rewards are not normalised (rest.py's --normalize-reward): they are 0 or 1 already.
7. The 100 held-out goals are drawn from the same cell centres with a seed no training uses: a fixed sample for
   every method and seed, not places never seen in training (there are at most 100 centres).
8. Far goals lie two or more rooms from the start's room: |column| + |row| on the maze's grid of rooms (ROOMS), the
   doors a shortest path passes, since every wall between two neighbouring rooms has a door.

Each method x seed is one job of the runner (`studies/downstream.py --one-run ...` in its own process, in
runs/downstream/<maze>/<method>/<seed>). Writes, in ./results: downstream_<maze>.json (each method x seed as soon as
it finishes, then per method the mean and 95% bootstrap interval over seeds) and downstream_<maze>.png (held-out
success against env steps).
"""

import os
import sys
import time
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Literal

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import code_paths  # noqa: E402  (before numpy and torch: their kernels fixed, as in rest.py)

import gymnasium as gym
import numpy as np
import torch

import mazes  # noqa: E402
import rest  # noqa: E402
from studies import navigation  # noqa: E402
from studies.plumbing import runner  # noqa: E402
from studies.plumbing.figures import band, plt, save  # noqa: E402
from studies.plumbing.stats import interval  # noqa: E402

RADIUS = 0.05  # choice 1
HELD_OUT_GOALS, HELD_OUT_SEED = 100, 20221128  # choice 7: training goals come from default_rng([seed, 1]) instead
ROOMS = {"DoorMaze": (2, 1), "4RoomMaze": (2, 2), "9RoomMaze": (3, 3)}  # rooms along x and y (choice 8)
BASELINES = ("untrained", "flat")
NavigationAlgo = navigation.AlgoName
SETTINGS = ("total_timesteps", "k", "num_envs", "controller_steps", "flat_steps", "eval_every")  # a job's flags


@dataclass
class Args(runner.Options):
    runs: tuple[str, ...] = ()
    """skills to compare, as name=folder of a finished maze run (rest=runs/navigation/9RoomMaze/rest/1); {seed} in
    the folder is replaced by each seed; the maze is the run's --env-id"""
    mazes: tuple[Literal["DoorMaze", "CenterMaze", "4RoomMaze", "9RoomMaze"], ...] = ()
    """mazes to run the baselines on besides those of --runs (the baselines run on every maze)"""
    navigation: tuple[NavigationAlgo, ...] = ()
    """algorithms whose skills are the navigation study's runs on every maze of --mazes
    (runs/navigation/<maze>/<algo>/<seed>, at the default budget); a run that is not there is trained first, as
    studies/navigation.py trains it, and recorded in its results file (results/navigation.json: a fresh clone can go
    on with --skip-existing); not beside a running navigation study, which writes that file too"""
    navigation_timesteps: int = 2_000_000
    """the budget of those runs (studies/navigation.py's --total-timesteps); another budget's runs are another
    navigation study's, --name navigation_<budget in millions>M (the 10M study's navigation_10M): its folders and file"""
    seeds: tuple[int, ...] = (1, 2, 3)
    """seeds of every method (torch, the training goals, the evaluation's action noise)"""
    total_timesteps: int = 300_000
    """env steps of every method's training, every step a skill takes included"""
    k: int = 10
    """env steps a controller action runs its skill for (fewer where the episode ends first)"""
    num_envs: int = 64
    """parallel episodes of every method's rollouts"""
    controller_steps: int = 8
    """controller decisions per env in one PPO iteration (at most K times as many env steps)"""
    flat_steps: int = rest.PRESETS["maze"]["num_steps"]
    """env steps per env in one PPO iteration of flat PPO (rest.py's maze default)"""
    eval_every: int = 20_000
    """evaluate on the held-out goals after the first iteration past every multiple of this many env steps"""
    output: str = "results/downstream_{maze}.json"
    """where the results go, per maze; the figure beside it as .png"""
    one_run: tuple[str, ...] = ()
    """what each of the study's jobs runs: ENV_ID METHOD SKILLS RUN_DIR, the method (of --seeds' first seed) over the
    skills of the run folder SKILLS ('' for none) trained into RUN_DIR/entry.json"""


# ----------------------------------------------------------------------------- the goal task
def goal_cells(maze):
    """(C, 2) centres of the reachable cells of the metric grid: where goals are drawn."""
    i, j = np.nonzero(mazes.reachable_cells(maze, mazes.DEFAULT_BINS))
    return (np.stack([i, j], 1) + 0.5) / mazes.DEFAULT_BINS


def held_out_goals(maze):
    cells = goal_cells(maze)
    return cells[np.random.default_rng(HELD_OUT_SEED).integers(len(cells), size=HELD_OUT_GOALS)]


def far_goals(maze, goals):
    """[G] bool: the goals two or more rooms from the start's room (choice 8); none in a maze without rooms."""
    if maze.name not in ROOMS:
        return np.zeros(len(goals), bool)
    shape = np.array(ROOMS[maze.name])
    rooms = np.minimum((np.vstack([maze.start, goals]) * shape).astype(int), shape - 1)  # [1 + G, 2]: column, row
    return np.abs(rooms[1:] - rooms[0]).sum(-1) >= 2


class GoalMazes:
    """`num_envs` goal episodes in one maze, stepped with mazes.PointMazeVectorEnv's physics (mazes.step_physics);
    not that env itself, whose copies all truncate and reset together: a goal episode ends where it reaches its goal.
    Each episode draws its goal from a generator seeded by `seed`, or copy k always gets goals[k]. Same-step
    autoreset as PointMazeVectorEnv: where an episode ends, the observation is already the next one's first and
    infos["final_obs"] holds every copy's real observation. step(actions, active) moves only the `active` copies:
    the others neither move nor spend time. `env_steps` counts every step of a copy, the budget's one counter."""

    def __init__(self, num_envs, maze, time_limit, seed=0, goals=None):
        self.num_envs, self.maze, self.time_limit = num_envs, maze, time_limit
        self.cells, self.rng, self.goals = goal_cells(maze), np.random.default_rng([seed, 1]), goals
        self.env_steps = 0

    def new_goals(self, copies):
        if self.goals is not None:
            return np.asarray(self.goals, dtype=np.float64)[copies]
        return self.cells[self.rng.integers(len(self.cells), size=len(copies))]

    def restart(self, done):
        self.position[done], self.velocity[done], self.elapsed[done] = self.maze.start, 0.0, 0
        self.goal[done] = self.new_goals(np.flatnonzero(done))

    def observe(self):
        return np.concatenate([self.position, self.velocity, self.goal], 1, dtype=np.float32)  # [E, 6]

    def reset(self):
        E = self.num_envs
        self.position, self.velocity = np.zeros((E, 2)), np.zeros((E, 2))
        self.elapsed, self.goal = np.zeros(E, np.int64), np.zeros((E, 2))
        self.restart(np.ones(E, bool))
        return self.observe()

    def step(self, actions, active=None):
        active = np.ones(self.num_envs, bool) if active is None else active
        actions = mazes.checked_actions(actions, (self.num_envs, 2))
        # step_physics works row by row: the active copies move exactly as they would with all the others
        self.position[active], self.velocity[active] = mazes.step_physics(
            self.position[active], self.velocity[active], actions[active], self.maze.walls)
        self.elapsed += active
        self.env_steps += int(active.sum())
        terminated = active & (np.linalg.norm(self.position - self.goal, axis=1) <= RADIUS)
        truncated = active & (self.elapsed >= self.time_limit)
        infos, done = {}, terminated | truncated
        if done.any():
            infos = {"final_obs": self.observe(), "_final_obs": done}
            self.restart(done)
        return self.observe(), terminated.astype(np.float64), terminated, truncated, infos


class SkillOptions:
    """The goal task as the controller sees it: its action k runs frozen skill k's own policy (rest.act with the
    run's args, on the (x, y, vx, vy) part) for K env steps of the GoalMazes inside, or until the episode ends
    (choice 3); its reward is the env's rewards summed over those steps (choice 4). `generator`: the skills' action
    noise (None: torch's global generator, as rest.py's training rollouts)."""

    def __init__(self, goal_envs, skill_args, skills, k, generator=None):
        self.envs, self.skill_args, self.skills, self.k, self.generator = goal_envs, skill_args, skills, k, generator
        self.num_envs = goal_envs.num_envs

    @property
    def env_steps(self):
        return self.envs.env_steps

    def reset(self):
        return self.envs.reset()

    def step(self, chosen, active=None):
        E = self.num_envs
        running = np.ones(E, bool) if active is None else active.copy()
        z, obs = torch.as_tensor(chosen, dtype=torch.long), self.envs.observe()
        reward, terminated, truncated, final = np.zeros(E), np.zeros(E, bool), np.zeros(E, bool), obs.copy()
        for _ in range(self.k):
            action = rest.act(self.skill_args, self.skills, torch.as_tensor(obs[:, :4]), z, self.generator)[3]
            obs, r, term, trunc, infos = self.envs.step(action, running)
            final[running] = infos.get("final_obs", obs)[running]
            reward, terminated, truncated = reward + r, terminated | term, truncated | trunc
            running &= ~(term | trunc)  # an ended episode's copy waits for the others: its next decision is new
            if not running.any():
                break
        return obs, reward, terminated, truncated, {"final_obs": final}


def make_task(maze, num_envs, skills, k, generator=None, **goals):
    """GoalMazes for flat PPO (skills None), SkillOptions over (skill_args, skill networks) for a controller."""
    goal_envs = GoalMazes(num_envs, maze, maze.horizon, **goals)  # choice 2: the maze's horizon
    return goal_envs if skills is None else SkillOptions(goal_envs, *skills, k, generator)


# ----------------------------------------------------------------------------- skills and the zero-learning baseline
def load_skills(folder):
    """A finished maze run's (args, training, views), or exit with one line saying why not."""
    if not os.path.isfile(os.path.join(folder, "checkpoint.pt")):
        runner.refuse(f"downstream.py: error: --runs {folder!r} holds no finished run (no checkpoint.pt)")
    args, training, views = rest.load_run(folder)
    if rest.env_family(args.env_id) != "maze":
        runner.refuse(f"downstream.py: error: --runs {folder!r} is a run of {args.env_id}, not of a maze")
    return args, training, views


def untrained_skills(env_id, seed):
    """Algorithm 1's initialisation for this maze and seed: N copies of one random policy, the floor."""
    args = rest.resolve_args(rest.Args(env_id=env_id, seed=seed))
    views = rest.Views(env_id, mazes.observation_space())
    return args, rest.new_training_state(args, views, mazes.action_space(), torch.device("cpu")), views


def reached_by_any(trajectories, goals, radius=RADIUS):
    """[G] bool: goal g lies within `radius` of a position a trajectory ((T+1, 2+) arrays) reached after a step;
    the start itself does not count, as the goal task checks only after steps."""
    positions = np.concatenate([t[1:, :2] for t in trajectories])  # [P, 2]
    return (np.linalg.norm(positions[None] - np.asarray(goals)[:, None], axis=-1) <= radius).any(1)


def zero_learning(skill_args, training, views, goals):
    """[G] bool: one rollout per skill from the start, as the first rollouts of rest.py's evaluation (its seeded
    generator, its horizon); a goal is reached when any of them passes within RADIUS of it."""
    trajectories = runner.evaluation_rollouts((skill_args, training, views), 1)
    return reached_by_any([rollouts[0] for rollouts in trajectories], goals)


# ----------------------------------------------------------------------------- PPO on the goal task (rest.py's)
def success_rates(reached, far):
    return dict(success=float(reached.mean()), far_success=float(reached[far].mean()) if far.any() else None)


@torch.no_grad()
def held_out_success(args, agent, task, generator):
    """[G] bool: whether the policy's one episode towards each held-out goal (copy g's goal) reaches it, its actions
    drawn by `generator` (a controller's task draws its skills' actions from it too)."""
    obs, E = task.reset(), task.num_envs
    reached, alive, z = np.zeros(E, bool), np.ones(E, bool), torch.zeros(E, dtype=torch.long)
    while alive.any():
        action = rest.act(args, [agent], torch.as_tensor(obs), z, generator)[3]
        obs, _, terminated, truncated, _ = task.step(action, alive)
        reached |= terminated
        alive &= ~(terminated | truncated)
    return reached


def train_policy(args, agent, task, thresholds, evaluate):
    """CleanRL's PPO loop with rest.py's parts until args.total_timesteps env steps are spent (choice 5): rollout,
    advantages, update. Returns the curve: at each threshold of env steps, `evaluate(agent)` after the first
    iteration that reached it (before any iteration for 0)."""
    optimizer = torch.optim.Adam(agent.parameters(), lr=args.learning_rate, eps=1e-5)
    E, T = args.num_envs, args.num_steps
    z = torch.zeros(E, dtype=torch.long)  # one network: rest.act's skill index is always 0
    obs, curve = task.reset(), []
    while True:
        due = sum(threshold <= task.env_steps for threshold in thresholds) - len(curve)
        if due:
            curve += [dict(env_steps=task.env_steps, **evaluate(agent))] * due
        if task.env_steps >= args.total_timesteps:
            return curve
        steps = {key: [] for key in rest.Rollout._fields}
        for _ in range(T):
            action, logprob, value, env_action = rest.act(args, [agent], torch.as_tensor(obs), z)
            next_obs, reward, terminated, truncated, infos = task.step(env_action)
            for key, item in zip(rest.Rollout._fields, (obs, infos.get("final_obs", next_obs), z, action, logprob,
                                                        value, reward.astype(np.float32), terminated, truncated)):
                steps[key].append(torch.as_tensor(item))
            obs = next_obs
        rollout = rest.Rollout(**{key: torch.stack(items) for key, items in steps.items()})  # each [T, E, ...]
        rest.ppo_iteration(args, [agent], [optimizer], rollout, rollout.obs.flatten(0, 1),
                           rollout.next_obs.flatten(0, 1), rollout.env_rewards, torch.as_tensor(obs), z, task.env_steps)


def run_method(method, folder, seed, env_id, maze, goals, args):
    """Train one method for one seed and evaluate it on the held-out goals along the way: what its entry measured."""
    started = time.time()
    torch.manual_seed(seed)  # the same entry whether the study ran through or was resumed
    far, entry = far_goals(maze, goals), {}
    skills, action_space = None, mazes.action_space()
    if method != "flat":
        skill_args, training, views = untrained_skills(env_id, seed) if folder is None else load_skills(folder)
        skills, action_space = (skill_args, training.skills), gym.spaces.Discrete(skill_args.num_skills)
        entry.update({f"any_skill_{key}": value for key, value in
                      success_rates(zero_learning(skill_args, training, views, goals), far).items()})
    # rest.py's PPO settings for mazes (rest.Args' defaults, rest.PRESETS["maze"]) with this rollout size
    ppo = rest.resolve_args(rest.Args(env_id=env_id, algo="ppo", seed=seed, num_envs=args.num_envs, num_steps=(
        args.flat_steps if skills is None else args.controller_steps), total_timesteps=args.total_timesteps,
        run_name="downstream"))
    agent = rest.Skill(6, action_space, ppo.hidden, ppo.actor_init_std)  # sees (x, y, vx, vy, goal x, goal y)
    task = make_task(maze, args.num_envs, skills, args.k, seed=seed)

    def evaluate(agent):  # the same action noise at every evaluation, from the seed
        generator = torch.Generator().manual_seed(seed)
        evaluation = make_task(maze, len(goals), skills, args.k, generator, goals=goals)
        return success_rates(held_out_success(ppo, agent, evaluation, generator), far)
    thresholds = list(range(0, args.total_timesteps, args.eval_every)) + [args.total_timesteps]
    entry["curve"] = train_policy(ppo, agent, task, thresholds, evaluate)
    entry.update(entry["curve"][-1], train_seconds=time.time() - started)
    return entry


# ----------------------------------------------------------------------------- the study
def settings_of(args, maze):
    """What an entry's numbers depend on besides method and seed: --skip-existing reuses only equal ones."""
    return dict(**{name: getattr(args, name) for name in SETTINGS}, time_limit=maze.horizon, radius=RADIUS)


def sources_per_maze(args):
    """maze name -> (Maze, env id, {method: folder template}), from --runs (each maze read from its run) and --mazes."""
    table = {name: (mazes.MAZES[name], f"{name}-v0", {algo: navigation.run_dir(name, algo, "{seed}",
                                                                               navigation_study(args).name)
                                                        for algo in args.navigation}) for name in args.mazes}
    for pair in args.runs:
        name, _, template = pair.partition("=")
        if not name or not template or name in BASELINES:
            runner.refuse(f"downstream.py: error: --runs {pair!r} must be name=folder, the name none of {BASELINES}")
        run_args = load_skills(template.replace("{seed}", str(args.seeds[0])))[0]
        maze = rest.maze_of(run_args)
        sources = table.setdefault(maze.name, (maze, run_args.env_id, {}))[2]
        if name in sources:
            runner.refuse(f"downstream.py: error: --runs names {name!r} twice for {maze.name}")
        sources[name] = template
    if not table:
        runner.refuse("downstream.py: error: give --runs name=folder (and/or --mazes for the baselines alone)")
    return table


def job(maze_name, maze, env_id, method, folder, seed, args):
    """One method x seed: `studies/downstream.py --one-run` in its own process (its skills by their absolute path, as
    a Ray node reads them); an entry is this run where its method, seed, skills folder and settings are."""
    directory = os.path.join("runs", "downstream", maze_name, method, str(seed))
    flags = [flag for name in SETTINGS for flag in ("--" + name.replace("_", "-"), str(getattr(args, name)))]
    return runner.Job(f"{maze_name} {method} seed {seed}", dict(method=method, seed=seed),
                      dict(method=method, seed=seed, skills=folder, settings=settings_of(args, maze)), directory,
                      [str(runner.ROOT / "studies" / "downstream.py"), "--one-run", env_id, method,
                       "" if folder is None else os.path.abspath(folder), directory, "--seeds", str(seed), *flags],
                      code=("studies/downstream.py",))  # the goal task and its PPO loop are this file's


def entry_of(job, finished):
    """A method x seed's entry: what ran, what its run measured (entry.json, with the code paths it ran on), the code
    that trained it."""
    return dict(job.key, **runner.read_json(os.path.join(job.run_dir, "entry.json")),
                training_code=finished["training_code"])


def navigation_study(args):
    """The navigation study whose runs give --navigation's skills: the default study at its budget, else the study
    of that budget, --name navigation_<budget in millions>M, so that a run of one budget never stands in for, or
    replaces, one of another."""
    steps = args.navigation_timesteps
    return navigation.Args(total_timesteps=steps, name="navigation" if steps == navigation.Args.total_timesteps
                           else f"navigation_{navigation.millions(steps)}")


def navigation_run(maze, algo, seed, args):
    """Train the navigation study's run of maze x algo x seed where its folder holds no finished run, as
    `studies/navigation.py --skip-existing` would, and record it in its results file unless that file has the run
    already (a fresh clone has the entries but not the folders): the entry recorded first stays, and a re-run's
    differences are printed (the same seed on another CPU can round differently and train to other skills).
    Whether the run is there."""
    options = navigation_study(args)
    study, job = navigation.study(options), navigation.job(maze, algo, seed, options)
    if runner.finished_folder(job) is not None:
        return True
    with runner.holding(study.results):
        recorded = next((e for e in runner.saved_entries(study) if runner.is_run(e, job)
                         and runner.trained_by_this_code(e.get("training_code"))), None)
        result = runner.train(study, job, resume=True, recording=recorded is None)
    if result is None:
        print(f"downstream.py: the navigation run {job.run_dir} failed (its stdout.log)", flush=True)
    elif recorded is not None and recorded["state_coverage_repeats"] != result["state_coverage_repeats"]:
        print(f"{maze} {algo} seed {seed}: trained again for its skills, SC {result['state_coverage']:.2f} MI "
              f"{result['mutual_information']:.2f}; {study.results} keeps the run recorded first, SC "
              f"{recorded['state_coverage']:.2f} MI {recorded['mutual_information']:.2f}", flush=True)
    return result is not None


def aggregate(entries):
    """Per method, over seeds (mean and 95% bootstrap interval): the final held-out success on all and on far goals,
    the zero-learning success, and the curve: per evaluation the mean env steps and the success's interval."""
    per_method = {}
    for entry in sorted(entries, key=lambda e: e["seed"]):
        per_method.setdefault(entry["method"], []).append(entry)
    for method, runs in per_method.items():
        cell = dict(seeds=[run["seed"] for run in runs], env_steps=float(np.mean([run["env_steps"] for run in runs])))
        for key in ("success", "far_success", "any_skill_success", "any_skill_far_success"):
            if all(run.get(key) is not None for run in runs):
                cell[key] = interval([run[key] for run in runs])
        per_method[method] = dict(cell, curve=[dict(env_steps=float(np.mean([p["env_steps"] for p in points])),
                                                    success=interval([p["success"] for p in points]))
                                               for points in zip(*(run["curve"] for run in runs))])
    return per_method


def report_of(entries, previous, maze_name, maze, args, **extra):
    """downstream_<maze>.json: the task, every entry by method/seed, the aggregates of those of these settings."""
    goals, settings = held_out_goals(maze), settings_of(args, maze)
    return dict(maze=maze_name, settings=settings, rooms=ROOMS.get(maze_name),
                far_goals=int(far_goals(maze, goals).sum()), held_out_goals=goals.tolist(),
                entries={f"{e['method']}/{e['seed']}": e for e in entries},
                aggregates=aggregate([e for e in entries if e["settings"] == settings]), **extra)


def status(entry):
    return (f"success {entry['success']:.2f} after {entry['env_steps']} env steps"
            + (f", any single skill {entry['any_skill_success']:.2f}" if entry["method"] != "flat" else ""))


def plot_curves(maze, table, path):
    """Held-out success against env steps: per method the mean over seeds, shaded its 95% interval; dashed, the
    zero-learning success of the same skills."""
    fig, ax = plt.subplots(figsize=(6, 4), layout="constrained")
    for colour, (method, cell) in zip((f"C{i}" for i in range(10)), table.items()):
        band(ax, np.array([p["env_steps"] for p in cell["curve"]]) / 1e3, [p["success"] for p in cell["curve"]],
             colour, method)
        if "any_skill_success" in cell:
            ax.axhline(cell["any_skill_success"]["mean"], color=colour, ls="--", lw=0.8)
    ax.set(xlabel="env steps (thousands)", ylabel=f"success on {HELD_OUT_GOALS} held-out goals", ylim=(0, 1),
           title=f"{maze}: goal reaching (dashed: any single skill, no learning)")
    ax.legend(fontsize=8)
    save(fig, path)


def main(args):
    if min(args.k, args.num_envs, args.controller_steps, args.flat_steps, args.eval_every,
           args.total_timesteps) < 1 or not args.seeds:
        runner.refuse("downstream.py: error: --k, --num-envs, --controller-steps, --flat-steps, --eval-every and "
                      "--total-timesteps must be positive, --seeds not empty")
    if args.output.replace("{maze}", "").count("{") or args.output.count("}") != args.output.count("{maze}"):
        runner.refuse(f"downstream.py: error: --output {args.output!r} may hold {{maze}} and no other braces")
    if args.one_run:  # one job of the study, in its own process
        torch.set_num_threads(1)  # small networks: one thread is the fastest (docs/speed.md)
        if len(args.one_run) != 4:
            runner.refuse(f"downstream.py: error: --one-run takes ENV_ID METHOD SKILLS RUN_DIR, got {args.one_run}")
        env_id, method, folder, directory = args.one_run
        maze = rest.maze_of(rest.resolve_args(rest.Args(env_id=env_id)))
        entry = run_method(method, folder or None, args.seeds[0], env_id, maze, held_out_goals(maze), args)
        runner.write_json(os.path.join(directory, "entry.json"), dict(entry, code_paths=code_paths.in_use()))
        return
    failed = []
    for maze_name, (maze, env_id, sources) in sources_per_maze(args).items():
        path = args.output.format(maze=maze_name)
        # seed after seed: a study stopped early has every method at its first seeds
        jobs = [job(maze_name, maze, env_id, method, sources[method].replace("{seed}", str(seed)) if method in sources
                    else None, seed, args) for seed in args.seeds for method in [*sources, *BASELINES]]
        prepare = {id(j): partial(navigation_run, maze_name, j.spec["method"], j.spec["seed"], args) for j in jobs
                   if j.spec["method"] in args.navigation and maze_name in args.mazes}
        study = runner.Study("downstream", path, entry_of, partial(report_of, maze_name=maze_name, maze=maze,
                                                                   args=args), status,
                             listed=lambda report: list(report.get("entries", {}).values()),
                             before=lambda j: prepare.get(id(j), lambda: True)())
        runs, report = runner.conduct(study, jobs, args)
        failed += report["failed"]
        table = report["aggregates"]
        plot_curves(maze_name, table, os.path.splitext(path)[0] + ".png")
        print(f"\n{maze_name:<14}{'success':>22}{'far goals':>22}{'any single skill':>22}   (mean [95% interval])")
        for method, cell in table.items():
            print(f"{method:<14}" + "".join(f"{cell[key]['mean']:>9.2f} [{cell[key]['ci95'][0]:.2f}, "
                                            f"{cell[key]['ci95'][1]:.2f}]" if key in cell else f"{'-':>22}"
                                            for key in ("success", "far_success", "any_skill_success")))
        print(f"wrote {path} and its figure")
    runner.exit_if_failed(failed)


if __name__ == "__main__":
    main(runner.cli(Args))
