"""Recurrent Skill Training (ReST), one file, read top to bottom as Algorithm 1 of "Unsupervised Skill Discovery
via Recurrent Skill Training" (NeurIPS 2022), with the parallel baselines DIAYN and DADS (and their -i variants).

    python rest.py --env-id DoorMaze-v0                      # ReST on the paper's 2D navigation
    python rest.py --env-id DoorMaze-v0 --algo diayn         # DIAYN (diayn-i: one network per skill)
    python rest.py --env-id Hopper-v4                        # MuJoCo locomotion (also Ant-v5, Walker2d-v4, ...)
    python rest.py --env-id Hopper-v4 --algo ppo --init-from runs/<run> --init-skill 3  # PPO from a skill
    python rest.py --env-id GridWorld2x2-v0 --num-skills 2   # the 2x2 world of Section 3
    python rest.py --eval runs/<run>                         # reload a checkpoint, evaluate again
    python rest.py --resume runs/<run>                       # continue a killed run

Sections: arguments, environments, networks (skill policy, RND pair, baseline models), intrinsic rewards (Eq. 7
for ReST, Eq. 3 for DIAYN, Eq. 4 for DADS), the algorithms (ALGORITHMS: one row each), PPO with GAE, the training
schedules (Algorithm 1), evaluation, checkpoints, main. Run folders, checkpoint files, value checks: runs.py.
"""

import contextlib
import copy
import dataclasses
import functools
import inspect
import json
import math
import os
import random
import sys
import time
from collections import namedtuple
from dataclasses import dataclass, field
from typing import Annotated, Literal, Optional

import code_paths  # before numpy and torch: their kernels fixed, so a seed trains alike on every AVX2 CPU, Intel or AMD
import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import tyro
from torch.distributions import Categorical, Normal

import gridworld  # noqa: F401  (registers GridWorld2x2-v0 and GridWorld-v0)
import mazes  # registers DoorMaze-v0, CenterMaze-v0, 4RoomMaze-v0, 9RoomMaze-v0
import robots  # the MuJoCo robots' metrics, figure and videos
from runs import (check_finite, check_init_from, check_values, fail, load_checkpoint, open_run_folder, parse,
                  restore_checkpoint, run_folder, saved_run, skill_to_start_from, typed_flags, unset,
                  write_atomically, write_checkpoint, write_evaluation)


# ----------------------------------------------------------------------------- arguments
# Every value the paper leaves out, per environment family, in one place (docs/implementation_details.md says why).
# Sources: CleanRL's PPO (64x64 networks for MuJoCo), the authors' code, our measurements (marked "ours").
PRESETS = {
    "maze": dict(  # ours: 12 rounds of 10 skills, M = 5 (the paper's Figure 3 shows M = 2, the authors' code 20)
        total_timesteps=2_000_000, epochs_per_skill=5,
        alpha=1.0,  # ours: errors are ~0.3 where a skill went and ~30 elsewhere: alpha 1 keeps both in range
        rnd_frequency=3.0, model_steps=10, model_learning_rate=3e-3,  # ours: ~100x RND error contrast (detail 4)
        num_envs=64, num_steps=50,  # ours: one whole DoorMaze episode per env and rollout
        num_minibatches=4, update_epochs=4, hidden=64, actor_init_std=0.01),
    "mujoco": dict(
        total_timesteps=1_000_000, epochs_per_skill=5, alpha=10.0, model_steps=80,  # alpha, steps: the authors'
        rnd_frequency=1.0, model_learning_rate=1e-3,
        # CleanRL's 2,048 samples and 10 epochs per PPO iteration, from 8 envs x 256 steps (ours), in minibatches
        # of 256 (the authors' code takes 20 full-batch policy steps per 10,000 samples)
        num_envs=8, num_steps=256, num_minibatches=8, update_epochs=10, hidden=64, actor_init_std=0.01),
    "gridworld": dict(
        total_timesteps=20_000, epochs_per_skill=4, alpha=1.0, rnd_frequency=1.0, model_steps=50,
        model_learning_rate=1e-3, num_envs=64, num_steps=2, num_minibatches=2, update_epochs=4, hidden=32,
        actor_init_std=3.0),  # ours: near-deterministic first rollouts, as Section 3 assumes; from a near-uniform
        # policy the 64 first rollouts visit all 4 states, every RND error is ~0 and nothing is learnt
}
MAZE_IDS, GRID_IDS = [f"{name}-v0" for name in mazes.MAZES], ["GridWorld2x2-v0"]
POSITIONS = "exclude_current_positions_from_observation"  # the locomotion envs' switch for the robot's position


@dataclass
class Args:
    env_id: str = "DoorMaze-v0"
    """a maze (DoorMaze-v0, CenterMaze-v0, 4RoomMaze-v0, 9RoomMaze-v0, or your own maze's .json file), MuJoCo
    (Hopper-v4, HalfCheetah-v4, Walker2d-v4, or their v5) or the grid world (GridWorld2x2-v0)"""
    algo: str = "rest"
    """a row of ALGORITHMS: rest (Algorithm 1), rest-parallel (its reward, the baselines' schedule), the parallel
    baselines diayn / dads (one skill-conditioned network) and diayn-i / dads-i (one network per skill), ppo (one
    policy on the environment's own reward: a check of the PPO inside), or one you add"""
    seed: int = 1  # seed of torch, numpy, random and the environments (0 to 2**32 - 1)
    run_name: Annotated[Optional[str], unset("{env_id}__{algo}__{seed}", "STR")] = None  # its folder under --runs-dir
    runs_dir: str = "runs"  # folder that holds the run folders
    overwrite: bool = False  # start anew in a run folder that already holds a run, deleting it
    cuda: bool = False  # run the networks on CUDA if available
    resume: Annotated[Optional[str], unset("none", "FOLDER")] = None  # continue the run saved in this folder
    eval: Annotated[Optional[str], unset("none", "FOLDER")] = None  # only evaluate this folder's run: eval.json again
    capture_video: bool = False  # MuJoCo: at each evaluation, one episode of each skill as videos/skill_<i>.mp4
    init_from: Annotated[Optional[str], unset("none", "FOLDER")] = None  # --algo ppo: start from a skill of this run
    init_skill: int = 0  # the skill of --init-from that PPO starts from (its policy, value and normaliser)

    num_skills: int = 10  # N, the number of skills
    epochs_per_skill: Optional[int] = None  # M, PPO iterations of a skill before the next (parallel: a block)
    alpha: Optional[float] = None  # temperature of the soft minimum of Eq. 7 (the authors' code: 10)
    hard_min: bool = False  # use the hard minimum of Eq. 6 instead of Eq. 7
    total_timesteps: Optional[int] = None  # environment steps over all skills, ReST's initial RND phase included
    rnd_error: Literal["sum", "mean"] = "sum"  # sum: the paper's ||f^(s) - f(s)||^2; mean: the authors' mean
    rnd_output_dim: int = 16  # k, the dimension of the RND target's output
    rnd_frequency: Optional[float] = None  # scale of the RND target's input weights: high keeps it hard to distil
    rnd_target: Literal["features", "authors"] = "features"
    """features: the target sin(W s + b) -> linear, W ~ N(0, frequency^2), and a ReLU predictor (ours, detail 4);
    authors: target and predictor both two-layer tanh MLPs with PyTorch's initialisation, as in the authors' code (their
    whole RND: --model-hidden 512 --rnd-output-dim 5 --rnd-error mean --model-learning-rate 0.01 --model-steps 80)"""
    model_hidden: int = 64  # width of the learned reward models (RND predictor, DIAYN discriminator, DADS dynamics)
    model_learning_rate: Optional[float] = None  # Adam learning rate of the learned reward models
    model_steps: Optional[int] = None  # full-batch steps per fit of the reward model on the latest rollout (Eq. 5)

    num_envs: Optional[int] = None  # parallel environments of one rollout
    num_steps: Optional[int] = None  # steps per env of one rollout (a PPO iteration: num_envs x num_steps)
    learning_rate: float = 3e-4  # Adam learning rate of policy and value
    anneal_lr: bool = False  # anneal the policy learning rate linearly to 0 over the run
    gamma: float = 0.99  # discount factor
    gae_lambda: float = 0.95  # lambda of generalised advantage estimation
    num_minibatches: Optional[int] = None  # minibatches per pass over one rollout
    update_epochs: Optional[int] = None  # passes over one rollout per PPO update
    norm_adv: bool = True  # normalise the advantages of each minibatch
    clip_coef: float = 0.2  # PPO's clipping of the probability ratio (and of the value change)
    clip_vloss: bool = True  # clip the value loss as PPO clips the policy's
    ent_coef: float = 0.0  # weight of the entropy bonus
    vf_coef: float = 0.5  # weight of the value loss
    max_grad_norm: float = 0.5  # the global gradient norm is clipped to this
    hidden: Optional[int] = None  # width of the two hidden layers of policy and value
    actor_init_std: Optional[float] = None
    """orthogonal-init scale of the policy's last layer: 0.01 (CleanRL) starts near-uniform, a large one
    near-deterministic, whose first rollouts are single paths as in Section 3's grid world"""
    normalize_reward: bool = True  # scale rewards by the running std of the return (CleanRL's NormalizeReward)

    eval_every_rounds: int = 5  # evaluate (eval.json and the figure) every this many rounds, and at the end
    eval_rollouts: int = 20  # rollouts per skill for the mutual information (the paper: 20; state coverage uses 1)
    eval_repeats: int = 3  # the metrics are computed this many times per model (the paper: 3)
    bins: int = mazes.DEFAULT_BINS  # cells per side of the metric grid over a maze
    maze: tyro.conf.Suppress[Optional[dict]] = None  # a maze file's data (resolve_args reads it): the run keeps it


for name, value in PRESETS["maze"].items():  # --help: what an unset (None) per-family flag becomes, from PRESETS
    Args.__annotations__[name] = Annotated[Optional[type(value)], unset(
        ", ".join(f"{family} {preset[name]}" for family, preset in PRESETS.items()), type(value).__name__.upper())]


@functools.cache
def env_family(env_id):
    """maze, gridworld, or mujoco: any gymnasium env whose constructor takes POSITIONS (Hopper, HalfCheetah,
    Walker2d, Ant, Swimmer, Humanoid, ...), so that the reward models can see positions the policy does not."""
    if env_id.endswith(".json") or env_id in MAZE_IDS:
        return "maze"  # a built-in maze, or your own from a file (mazes.load_maze)
    if env_id in GRID_IDS:
        return "gridworld"
    with contextlib.suppress(Exception):  # not registered, or an entry point that cannot be imported here
        creator = gym.envs.registration.load_env_creator(gym.spec(env_id).entry_point)
        if POSITIONS in inspect.signature(creator).parameters:
            return "mujoco"
    fail(f"--env-id {env_id!r} is none of {', '.join(MAZE_IDS + GRID_IDS)}, a maze's .json file, or a MuJoCo "
         f"locomotion env (Hopper-v4, Ant-v5, ...: a registered env whose constructor takes {POSITIONS})")


def resolve_args(args):
    """Fill the per-family defaults and refuse bad values with one line naming them."""
    args = dataclasses.replace(args)  # the caller's Args stay as they were
    for key, value in PRESETS[env_family(args.env_id)].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.algo not in ALGORITHMS:
        fail(f"--algo {args.algo!r} is none of ALGORITHMS: {', '.join(ALGORITHMS)}")
    row = ALGORITHMS[args.algo]
    if args.env_id.endswith(".json") or args.maze is not None:  # a maze file's run, or a checkpoint's saved maze
        try:
            args.maze = mazes.maze_for_run(args.env_id, args.maze)
        except ValueError as error:
            fail(f"--env-id {error}" if args.maze is None else f"the run's saved maze: {error}")
    label = args.maze["name"] if args.maze else args.env_id
    args.run_name = f"{label}__{args.algo}__{args.seed}" if args.run_name is None else args.run_name
    args.num_skills = row.num_skills or args.num_skills
    if args.init_from and row.num_skills != 1:
        fail(f"--init-from starts a one-skill algorithm (--algo ppo) from a saved skill; --algo {args.algo} "
             "starts from random networks")
    if args.capture_video and env_family(args.env_id) != "mujoco":
        fail(f"--capture-video renders MuJoCo envs; {args.env_id} draws its skills in skills.png instead")
    check_values(args, fixed=("num_skills",) if row.num_skills else ())  # every number in its range (runs.RANGES)
    return args


def seed_of(args, what, index=0):
    """Every seed a run derives from --seed. Each block of training (index round * N + skill; the initial RND
    phase: -1 - skill) starts its episodes from its own seed, so a resumed run goes on exactly as the uninterrupted
    one; evaluation and videos have their own seeds, so their numbers never depend on how training went."""
    return {"block": (args.seed * 1_000_003 + index) % 2**32, "evaluation": 10_000_019 + args.seed * 101 + index,
            "video": 20_000_003 + args.seed * 101 + index, "evaluation actions": args.seed + 12345,
            "video actions": args.seed + 54321}[what]


# ----------------------------------------------------------------------------- environments
def maze_of(args):
    """A maze run's Maze: a built-in one by its id, or your own (--env-id path/to/maze.json) from the data that
    resolve_args read from the file and the run keeps in its checkpoint and eval.json (mazes.maze_for_run)."""
    try:
        return mazes.MAZES[args.env_id[:-len("-v0")]] if args.maze is None else mazes.maze_of_data(args.maze)
    except ValueError as error:
        fail(f"--env-id {error}")


def make_envs(args, num_envs):
    """A vector of envs with same-step autoreset: where an episode ends, `obs` is already the next one's first and
    infos['final_obs'] holds the real last one; infos['episode'] its return and length (RecordEpisodeStatistics)."""
    family = env_family(args.env_id)
    if family == "maze":
        envs = mazes.PointMazeVectorEnv(num_envs, maze=maze_of(args))  # natively batched
    else:
        kwargs = {POSITIONS: False} if family == "mujoco" else {}
        envs = gym.make_vec(args.env_id, num_envs=num_envs, vectorization_mode="sync",
                            vector_kwargs={"autoreset_mode": gym.vector.AutoresetMode.SAME_STEP}, **kwargs)
    return gym.wrappers.vector.RecordEpisodeStatistics(envs)


class Views:
    """Which part of an observation the policy sees and which the reward models see. Mazes: policy (x, y, vx, vy),
    reward models (x, y), where coverage is measured. MuJoCo: the reward models see everything, the policy all but
    the `positions` leading entries (x, or x and y: the authors' code). Grid world: both see the one-hot state."""

    def __init__(self, env_id, space):
        family = env_family(env_id)
        self.discrete = isinstance(space, gym.spaces.Discrete)
        self.positions = int(np.subtract(*[gym.make(env_id, **{POSITIONS: exclude}).observation_space.shape[0]
                                           for exclude in (False, True)])) if family == "mujoco" else 0
        self.size = int(space.n) if self.discrete else space.shape[0]
        self.policy = {"maze": slice(0, 4), "mujoco": slice(self.positions, self.size)}.get(family, slice(0, self.size))
        self.model = {"maze": slice(0, 2)}.get(family, slice(0, self.size))
        self.policy_dim, self.model_dim = len(range(self.size)[self.policy]), len(range(self.size)[self.model])

    def encode(self, obs):
        obs = np.asarray(obs)
        return np.eye(self.size, dtype=np.float32)[obs.astype(np.int64)] if self.discrete else obs.astype(np.float32)

    def real_next(self, next_obs, info):
        """s_{t+1} as it really was: the final observation where an episode just ended."""
        real, mask = next_obs.copy(), info.get("_final_obs")
        if mask is not None and mask.any():
            real[mask] = self.encode(np.stack(info["final_obs"][mask]))
        return real


# ----------------------------------------------------------------------------- networks
def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias_const)
    return layer


def mlp(inputs, hidden, outputs, activation=nn.ReLU):
    """The learned reward models' network: two hidden layers (ReLU; the authors' RND: tanh)."""
    return nn.Sequential(nn.Linear(inputs, hidden), activation(), nn.Linear(hidden, hidden), activation(),
                         nn.Linear(hidden, outputs))


class TanhMLP(nn.Sequential):
    """Policy and value networks: two tanh hidden layers, orthogonal init (CleanRL). forward calls the layers' functions
    itself (same numbers): on the few states acting passes, each module call costs as much as the layer's arithmetic."""

    def __init__(self, inputs, hidden, outputs, last_std):
        super().__init__(layer_init(nn.Linear(inputs, hidden)), nn.Tanh(), layer_init(nn.Linear(hidden, hidden)),
                         nn.Tanh(), layer_init(nn.Linear(hidden, outputs), std=last_std))

    def forward(self, x):
        first, _, second, _, last = self
        x = torch.tanh(F.linear(torch.tanh(F.linear(x, first.weight, first.bias)), second.weight, second.bias))
        return F.linear(x, last.weight, last.bias)


class RunningMeanStd(nn.Module):
    """Running mean and variance (parallel-variance update); buffers, so checkpoints keep them."""

    def __init__(self, shape):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape))
        self.register_buffer("var", torch.ones(shape))
        self.register_buffer("count", torch.tensor(1e-4))

    def update(self, x):
        batch_mean, batch_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, total = batch_mean - self.mean, self.count + n
        self.mean += delta * n / total
        self.var.copy_((self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total)
        self.count.fill_(total)

    def normalize(self, x, clip=10.0):
        """Row-major in any layout (matmul sums depend on it): same states, same numbers; rsqrt not sqrt: code_paths."""
        return torch.clamp((x - self.mean) * torch.rsqrt(self.var + 1e-8), -clip, clip).contiguous()


class Skill(nn.Module):
    """A skill's policy and value networks (pi_i) with its observation normaliser and return statistics: all
    one skill learns, so one skill can change while the others stay fixed. Shared: one Skill sees (obs, one-hot z)."""

    def __init__(self, obs_dim, action_space, hidden, actor_init_std):
        super().__init__()
        self.obs_rms, self.return_rms = RunningMeanStd(obs_dim), RunningMeanStd(())
        self.discrete = isinstance(action_space, gym.spaces.Discrete)
        out = int(action_space.n) if self.discrete else action_space.shape[0]
        self.critic, self.actor = TanhMLP(obs_dim, hidden, 1, 1.0), TanhMLP(obs_dim, hidden, out, actor_init_std)
        if not self.discrete:
            self.actor_logstd = nn.Parameter(torch.zeros(1, out))
            self.register_buffer("action_low", torch.as_tensor(action_space.low, dtype=torch.float32))
            self.register_buffer("action_high", torch.as_tensor(action_space.high, dtype=torch.float32))

    def value(self, obs):
        return self.critic(self.obs_rms.normalize(obs)).squeeze(-1)

    def policy_output(self, x):
        """pi(.|s) at normalised observations x: (logits,), or the Gaussian's (mean, state-independent log std)."""
        out = self.actor(x)
        return (out,) if self.discrete else (out, self.actor_logstd.expand_as(out))


def log_prob(params, action, discrete, entropy=False):
    """log pi(a|s) from Skill.policy_output, with `entropy` its entropy too (PPO's update): a Categorical over the grid
    world's moves, or CleanRL's diagonal Gaussian written out (torch.distributions costs more than the networks)."""
    if discrete:
        dist = Categorical(logits=params[0], validate_args=False)
        return (dist.log_prob(action), dist.entropy()) if entropy else dist.log_prob(action)
    mean, logstd = params
    log_sqrt_2pi = 0.5 * math.log(2 * math.pi)
    log_p = (-0.5 * ((action - mean) / logstd.exp()) ** 2 - logstd - log_sqrt_2pi).sum(-1)
    return (log_p, (0.5 + log_sqrt_2pi + logstd).sum(-1)) if entropy else log_p


class RNDPair(nn.Module):
    """A pair of RND networks (Section 3.2): a fixed random target f and a trained predictor f^. Our target is random
    features s -> sin(W s + b) -> linear, W scaled by `frequency` (a smooth, low-frequency one is distilled everywhere
    after a few updates on any data, and its error stops telling unvisited states); the authors' pair: two tanh MLPs."""

    def __init__(self, obs_dim, hidden, output_dim, frequency, error, target="features"):
        super().__init__()
        self.obs_rms, self.error_kind = RunningMeanStd(obs_dim), error
        if target == "features":
            self.target_in = nn.Linear(obs_dim, hidden)
            nn.init.normal_(self.target_in.weight, std=frequency)
            nn.init.uniform_(self.target_in.bias, -math.pi, math.pi)
            self.target_out = nn.Linear(hidden, output_dim)
            self.predictor = mlp(obs_dim, hidden, output_dim)
        else:
            self.target_mlp, self.predictor = (mlp(obs_dim, hidden, output_dim, nn.Tanh) for _ in range(2))
        for name, p in self.named_parameters():
            p.requires_grad_(name.startswith("predictor"))  # the target stays fixed
        self.fit_inputs = None

    def target(self, x):
        return self.target_mlp(x) if hasattr(self, "target_mlp") else self.target_out(torch.sin(self.target_in(x)))

    def squared_error(self, x, target):
        squared = (self.predictor(x) - target) ** 2
        return squared.sum(-1) if self.error_kind == "sum" else squared.mean(-1)

    def rnd_error(self, obs):
        """||f^(s) - f(s)||^2 (the paper) or its mean over the k outputs (the authors' code)."""
        x = self.obs_rms.normalize(obs, clip=5.0)
        return self.squared_error(x, self.target(x))

    def update_statistics(self, obs, next_obs):
        self.obs_rms.update(torch.cat([obs, next_obs]))
        self.fit_inputs = None  # a new fit

    def loss(self, obs, next_obs, z):
        """Eq. 5: the mean RND error over the visited states (SkillRNDs.fit), x and f(s) fixed through a fit."""
        if self.fit_inputs is None or self.fit_inputs[0] is not obs:
            x = self.obs_rms.normalize(torch.cat([obs, next_obs]), clip=5.0)
            self.fit_inputs = obs, x, self.target(x)
        return self.squared_error(*self.fit_inputs[1:]).mean()


class Discriminator(nn.Module):
    """DIAYN's learned discriminator q_phi(z|s) over the next state."""

    def __init__(self, obs_dim, num_skills, hidden):
        super().__init__()
        self.obs_rms, self.net = RunningMeanStd(obs_dim), mlp(obs_dim, hidden, num_skills)

    def log_q(self, obs, next_obs):
        """[B, N]: log q(z_j | s') for every skill j."""
        return F.log_softmax(self.net(self.obs_rms.normalize(next_obs)), -1)

    def update_statistics(self, obs, next_obs):
        self.obs_rms.update(next_obs)

    def loss(self, obs, next_obs, z):
        return F.nll_loss(self.log_q(obs, next_obs), z)


class SkillDynamics(nn.Module):
    """DADS's skill dynamics q_phi(s'-s | s, z): unit-variance Gaussian over normalised s'-s, mean f(s, one-hot z)."""

    def __init__(self, obs_dim, num_skills, hidden):
        super().__init__()
        self.num_skills, self.obs_rms, self.delta_rms = num_skills, RunningMeanStd(obs_dim), RunningMeanStd(obs_dim)
        self.net = mlp(obs_dim + num_skills, hidden, obs_dim)

    def log_q(self, obs, next_obs):
        """[B, N]: log q(s'-s | s, z_j) for every skill j."""
        x, delta = self.obs_rms.normalize(obs), self.delta_rms.normalize(next_obs - obs)
        B, N = x.shape[0], self.num_skills
        mean = self.net(torch.cat([x.repeat_interleave(N, 0), torch.eye(N, device=x.device).repeat(B, 1)], -1))
        return Normal(mean.view(B, N, -1), 1.0).log_prob(delta[:, None]).sum(-1)

    def update_statistics(self, obs, next_obs):
        self.obs_rms.update(obs)
        self.delta_rms.update(next_obs - obs)

    def loss(self, obs, next_obs, z):
        """-log q(s'-s | s, z) of each sample's own skill only (the reward needs all N; the fit does not)."""
        x, delta = self.obs_rms.normalize(obs), self.delta_rms.normalize(next_obs - obs)
        mean = self.net(torch.cat([x, F.one_hot(z, self.num_skills).float()], -1))
        return -Normal(mean, 1.0).log_prob(delta).sum(-1).mean()


# ----------------------------------------------------------------------------- intrinsic rewards
def rest_reward(errors, skill, alpha, hard_min=False):
    """[B] ReST's reward of skill i for every next state s_{t+1} of a batch; errors: [N, B], row j = skill j's RND
    error ||f^_j(s_{t+1}) - f_j(s_{t+1})||^2. Only the OTHER skills j != i count: skill i's own RND never does."""
    others = torch.cat([errors[:skill], errors[skill + 1:]])  # [N-1, B]
    if hard_min:
        return others.min(0).values  # Eq. 6
    # Eq. 7: -log[(1/(N-1)) sum_{j != i} exp(-alpha e_j)], as a log-sum-exp so huge errors stay finite
    return -(torch.logsumexp(-alpha * others, 0) - math.log(others.shape[0]))


def diayn_reward(log_q, z):
    """Eq. 3: log q_phi(z|s') - log p(z), p(z) uniform over the N skills."""
    return log_q.gather(1, z[:, None]).squeeze(1) + math.log(log_q.shape[1])


def dads_reward(log_q, z):
    """Eq. 4 in DADS's form: log q(s'|s,z) - log (1/N) sum_j q(s'|s,z_j), exact over N skills."""
    return log_q.gather(1, z[:, None]).squeeze(1) - (torch.logsumexp(log_q, 1) - math.log(log_q.shape[1]))


def fit_network(network, optimizer, obs, next_obs, z, steps):
    """Fit a reward model's network (RND predictor: Eq. 5) on the latest samples by `steps` full-batch Adam steps."""
    network.update_statistics(obs, next_obs)
    for _ in range(steps):
        loss = network.loss(obs, next_obs, z)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return loss.item()


class RewardModel:
    """What an algorithm learns besides its skills: its networks, each with its Adam optimiser, their reward and their
    fit. A new algorithm is one subclass and one row of ALGORITHMS (docs/adding_an_algorithm.md)."""

    def __init__(self, args, networks):
        self.args, self.networks = args, networks
        self.optimizers = [torch.optim.Adam([p for p in network.parameters() if p.requires_grad],
                                            lr=args.model_learning_rate, fused=True) for network in networks]

    def reward(self, obs, next_obs, z, env_reward):
        """[B] the reward of each transition (s, s', z) of a flat batch of model views; env_reward: the env's own."""
        raise NotImplementedError

    def fit(self, obs, next_obs, z, dones):
        """Fit every network on the whole rollout (flat batches; dones [T, E]); the mean loss, None if no network."""
        losses = [fit_network(network, optimizer, obs, next_obs, z, self.args.model_steps)
                  for network, optimizer in zip(self.networks, self.optimizers)]
        return float(np.mean(losses)) if losses else None

    def learning(self, skill):
        """The networks that learn while `skill` trains alone (the recurrent schedule)."""
        return self.networks


class EnvironmentReward(RewardModel):
    """No intrinsic reward: PPO on the environment's own reward."""

    def __init__(self, args, obs_dim, device):
        super().__init__(args, [])

    def reward(self, obs, next_obs, z, env_reward):
        return env_reward


class SkillRNDs(RewardModel):
    """ReST: one RND pair per skill, all copies of ONE random pair (Algorithm 1's initialisation); skill i's reward
    is Eq. 7 over the OTHER skills' RND errors, and each predictor fits only the states its own skill visited."""

    def __init__(self, args, obs_dim, device):
        rnd = RNDPair(obs_dim, args.model_hidden, args.rnd_output_dim, args.rnd_frequency, args.rnd_error,
                      args.rnd_target)
        super().__init__(args, [copy.deepcopy(rnd).to(device) for _ in range(args.num_skills)])

    def reward(self, obs, next_obs, z, env_reward):
        errors = torch.stack([rnd.rnd_error(next_obs) for rnd in self.networks], 1)  # [B, N]: every skill's RND on s'
        return per_network(self.args, z, lambda skill, mask: (  # the samples of each skill that acted: Eq. 7
            rest_reward(pick(errors, mask).T, skill, self.args.alpha, self.args.hard_min),))[0]

    def fit(self, obs, next_obs, z, dones):
        """Each skill's predictor on the states it visited, every s_{t+1} and the s_t no step led to (the rollout's
        and each new episode's first: the start counts as visited, as in the grid world of Section 3.2)."""
        first = torch.cat([torch.ones_like(dones[:1]), dones[:-1]]).flatten()
        return float(np.mean([fit_network(self.networks[s], self.optimizers[s], obs[first & (z == s)], next_obs[z == s],
                                          z[z == s], self.args.model_steps) for s in z.unique().tolist()]))

    def learning(self, skill):
        return self.networks[skill:skill + 1]


class DIAYNReward(RewardModel):
    """DIAYN: one discriminator q_phi(z|s') for all skills, fitted on the whole rollout; the reward is Eq. 3."""
    network, reward_of_log_q = Discriminator, staticmethod(diayn_reward)

    def __init__(self, args, obs_dim, device):
        super().__init__(args, [self.network(obs_dim, args.num_skills, args.model_hidden).to(device)])

    def reward(self, obs, next_obs, z, env_reward):
        return self.reward_of_log_q(self.networks[0].log_q(obs, next_obs), z)


class DADSReward(DIAYNReward):
    """DADS: one skill-dynamics model q_phi(s'-s | s, z) for all skills; the reward is Eq. 4."""
    network, reward_of_log_q = SkillDynamics, staticmethod(dads_reward)


# ----------------------------------------------------------------------------- the algorithms
@dataclass(frozen=True)
class Algorithm:
    """A row of ALGORITHMS: everything the training, evaluation and checkpoints ask of an algorithm."""
    reward_model: type  # a RewardModel subclass: its networks, its reward, its fit
    shared: bool  # one skill-conditioned network (one-hot z input) for all skills, or one network per skill
    schedule: Literal["recurrent", "parallel"]  # one skill at a time (Algorithm 1), or every skill every iteration
    initial_phase: bool  # Algorithm 1's first loop: every skill collects a rollout and fits its model before PPO
    label: str  # its name in figures and tables
    num_skills: Optional[int] = None  # an N of its own (PPO: 1); None: --num-skills


ALGORITHMS = {
    "rest": Algorithm(SkillRNDs, shared=False, schedule="recurrent", initial_phase=True, label="ReST"),
    "rest-parallel": Algorithm(SkillRNDs, shared=False, schedule="parallel", initial_phase=True,
                               label="ReST, parallel"),  # the ablation: ReST's reward with the baselines' schedule
    "diayn": Algorithm(DIAYNReward, shared=True, schedule="parallel", initial_phase=False, label="DIAYN"),
    "diayn-i": Algorithm(DIAYNReward, shared=False, schedule="parallel", initial_phase=False, label="DIAYN-i"),
    "dads": Algorithm(DADSReward, shared=True, schedule="parallel", initial_phase=False, label="DADS"),
    "dads-i": Algorithm(DADSReward, shared=False, schedule="parallel", initial_phase=False, label="DADS-i"),
    "ppo": Algorithm(EnvironmentReward, shared=False, schedule="recurrent", initial_phase=False, label="PPO",
                     num_skills=1),
}
Args.__annotations__["algo"] = Annotated[str, tyro.conf.arg(metavar="{" + ",".join(ALGORITHMS) + ",...}")]


def algorithm(args):
    """The row of the run's algorithm."""
    return ALGORITHMS[args.algo]


# ----------------------------------------------------------------------------- PPO with GAE
def groups(args, z):
    """(network index, mask of samples) pairs: one network per skill, or one for all (mask None)."""
    if algorithm(args).shared:
        return [(0, None)]
    first = z.reshape(-1)[0]
    if bool((z == first).all()):  # the recurrent schedule: one skill acts, no masks needed
        return [(int(first), None)]
    return [(skill, z == skill) for skill in z.unique().tolist()]


def pick(x, mask):
    """The samples of one group (all of them when the mask is None)."""
    return x if mask is None else x[mask]


def policy_input(args, obs, z):
    """A shared network also sees the one-hot skill; an independent one sees the state only."""
    return torch.cat([obs, F.one_hot(z, args.num_skills).float()], -1) if algorithm(args).shared else obs


def per_network(args, z, compute):
    """compute(network, mask) -> a tuple of tensors, for each network that plays a skill in z, gathered over all."""
    parts = [(mask, compute(n, mask)) for n, mask in groups(args, z)]
    if parts[0][0] is None:
        return parts[0][1]
    gathered = tuple(t.new_empty((len(z),) + t.shape[1:]) for t in parts[0][1])
    for mask, results in parts:
        for whole, part in zip(gathered, results):
            whole[mask] = part
    return gathered


@torch.no_grad()
def act(args, skills, obs, z, generator=None, greedy=False):
    """Every env's action from its own skill's networks (training rollouts, evaluation and videos): sampled (or the
    mode), its log-probability, the value, and the action as the env takes it. The noise is drawn once for all
    envs, on the CPU, so a seeded generator gives the same actions whichever device the networks are on."""
    def outputs(n, mask):
        x = skills[n].obs_rms.normalize(policy_input(args, pick(obs, mask), pick(z, mask)))
        return *skills[n].policy_output(x), skills[n].critic(x).squeeze(-1)
    *params, value = per_network(args, z, outputs)
    if skills[0].discrete:
        action = env_action = params[0].argmax(-1) if greedy else torch.multinomial(
            params[0].softmax(-1).cpu(), 1, generator=generator).squeeze(-1).to(obs.device)
    else:
        mean, logstd = params
        noise = 0.0 if greedy else torch.randn(mean.shape, generator=generator).to(obs.device)
        action = mean + logstd.exp() * noise
        env_action = action.clamp(skills[0].action_low, skills[0].action_high)  # the env's box
    return action, log_prob(params, action, skills[0].discrete), value, env_action.cpu().numpy()


def values_of(args, skills, obs, z):
    return per_network(args, z, lambda n, mask: (
        skills[n].value(policy_input(args, pick(obs, mask), pick(z, mask))),))[0]


@dataclass
class Episodes:
    """The envs' running episodes within one block of training."""
    obs: np.ndarray  # [E, obs] encoded observations of the envs now
    z: torch.Tensor  # [E] the skill of each env's episode
    draw_skills: bool  # the parallel schedule: each new episode draws z ~ p(z)
    running_return: torch.Tensor  # [E] discounted return, for the reward's running scale
    finished: list = field(default_factory=list)  # (return, length) of the episodes ended since the last log


# num_steps steps of every env, each field [T, E, ...]; next_obs[t] is the real s_{t+1}
Rollout = namedtuple("Rollout", "obs next_obs z actions logprobs values env_rewards terminated truncated")


def collect_rollout(args, training, envs, views, episodes):
    """num_steps steps of every env, each env acting with the skill of its current episode."""
    steps, device = {key: [] for key in Rollout._fields}, training.device
    obs, z = episodes.obs, episodes.z
    for _ in range(args.num_steps):
        action, logprob, value, env_action = act(args, training.skills,
                                                 torch.as_tensor(obs[:, views.policy], device=device), z)
        raw_next, reward, terminated, truncated, info = envs.step(env_action)
        next_obs = views.encode(raw_next)
        for key, item in zip(steps, (obs, views.real_next(next_obs, info), z, action, logprob, value,
                                     reward.astype(np.float32), terminated, truncated)):
            steps[key].append(torch.as_tensor(item, device=device))
        done = terminated | truncated
        if done.any():
            episodes.finished += list(zip(info["episode"]["r"][done], info["episode"]["l"][done]))
            if episodes.draw_skills:  # a new episode draws its skill z ~ p(z)
                z = z.clone()  # never changed in place: the rollout keeps each step's z
                z[torch.as_tensor(done, device=device)] = torch.randint(args.num_skills, (int(done.sum()),)).to(device)
        obs = next_obs
    episodes.obs, episodes.z = obs, z
    return Rollout(**{key: torch.stack(items) for key, items in steps.items()})


def scale_rewards(args, skills, rewards, dones, z, episodes):
    """Divide rewards by the running std of the discounted return (CleanRL's NormalizeReward), each network keeping
    its own statistics. The running return of each env restarts when its episode ends: it never mixes two skills."""
    returns, running = torch.zeros_like(rewards), episodes.running_return
    for t in range(rewards.shape[0]):
        running = running * args.gamma + rewards[t]
        returns[t] = running
        running = running * (~dones[t])
    episodes.running_return = running
    rewards, returns, z = rewards.flatten(), returns.flatten(), z.flatten()

    def scaled(n, mask):
        skills[n].return_rms.update(pick(returns, mask))
        return (torch.clamp(pick(rewards, mask) * torch.rsqrt(skills[n].return_rms.var + 1e-8), -10.0, 10.0),)
    return per_network(args, z, scaled)[0].view(dones.shape)


def compute_gae(rewards, values, next_value, dones, gamma, gae_lambda):
    """Generalised advantage estimation. dones[t]: episode ended at step t (truncation's bootstrap is in rewards[t])."""
    T, advantages, last = rewards.shape[0], torch.zeros_like(rewards), torch.zeros_like(next_value)
    for t in reversed(range(T)):
        following = next_value if t == T - 1 else values[t + 1]
        not_done = (~dones[t]).to(rewards.dtype)
        delta = rewards[t] + gamma * following * not_done - values[t]
        advantages[t] = last = delta + gamma * gae_lambda * not_done * last
    return advantages, advantages + values


def ppo_update(args, skill, optimizer, obs, actions, logprobs, values, advantages, returns, minibatch_size):
    """CleanRL's PPO update of one network. Independent skill networks each get their share of the rollout in
    minibatches of the same size, so every algorithm takes as many steps."""
    batch_size, minibatch_size = obs.shape[0], min(minibatch_size, obs.shape[0])
    x = skill.obs_rms.normalize(obs)  # the normaliser stays fixed during the update
    params, clipfracs = [p for p in skill.parameters() if p.requires_grad], []
    for _ in range(args.update_epochs):
        order = torch.randperm(batch_size)  # shuffled once per epoch; each minibatch a slice of it
        shuffled = [t[order] for t in (x, actions, logprobs, advantages, values, returns)]
        for start in range(0, batch_size - minibatch_size + 1, minibatch_size):
            mb_x, mb_actions, mb_logprobs, mb_adv, mb_values, mb_returns = (
                t[start:start + minibatch_size] for t in shuffled)
            newlogprob, entropy = log_prob(skill.policy_output(mb_x), mb_actions, skill.discrete, entropy=True)
            logratio = newlogprob - mb_logprobs
            ratio = logratio.exp()
            with torch.no_grad():
                approx_kl = ((ratio - 1) - logratio).mean()
                clipfracs.append(((ratio - 1.0).abs() > args.clip_coef).float().mean().item())
            if args.norm_adv and minibatch_size > 1:
                mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
            pg_loss = torch.max(-mb_adv * ratio,
                                -mb_adv * torch.clamp(ratio, 1 - args.clip_coef, 1 + args.clip_coef)).mean()
            newvalue = skill.critic(mb_x).squeeze(-1)
            if args.clip_vloss:
                v_clipped = mb_values + torch.clamp(newvalue - mb_values, -args.clip_coef, args.clip_coef)
                v_loss = 0.5 * torch.max((newvalue - mb_returns) ** 2, (v_clipped - mb_returns) ** 2).mean()
            else:
                v_loss = 0.5 * ((newvalue - mb_returns) ** 2).mean()
            entropy = entropy.mean()
            loss = pg_loss - args.ent_coef * entropy + args.vf_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(params, args.max_grad_norm)
            optimizer.step()
    return dict(policy_loss=pg_loss.item(), value_loss=v_loss.item(), entropy=entropy.item(),
                approx_kl=approx_kl.item(), clipfrac=float(np.mean(clipfracs)))


def ppo_iteration(args, skills, optimizers, rollout, obs, next_obs, rewards, last_obs, last_z, global_step):
    """PPO on one collected rollout: the time-limit bootstrap, GAE, the update of every network that acted, then its
    observation normaliser. obs, next_obs: the rollout's flat policy views [T * E, ...]; rewards [T, E] as PPO sees
    them; last_obs, last_z: the envs' state after the rollout. Returns the update's statistics."""
    T, E = rewards.shape
    z, dones = rollout.z.flatten(), rollout.terminated | rollout.truncated
    bootstrap = (rollout.truncated & ~rollout.terminated).flatten()  # time limits bootstrap from V(real final obs)
    final_values = torch.zeros(T * E, device=rewards.device)
    with torch.no_grad():
        if bootstrap.any():
            final_values[bootstrap] = values_of(args, skills, next_obs[bootstrap], z[bootstrap])
        last_value = values_of(args, skills, last_obs, last_z)
    advantages, returns = compute_gae(rewards + args.gamma * final_values.view(T, E), rollout.values, last_value,
                                      dones, args.gamma, args.gae_lambda)
    per_skill, samples = [], (rollout.actions.flatten(0, 1), rollout.logprobs.flatten(), rollout.values.flatten(),
                              advantages.flatten(), returns.flatten())
    for n, mask in groups(args, z):
        if args.anneal_lr:
            optimizers[n].param_groups[0]["lr"] = (1.0 - global_step / args.total_timesteps) * args.learning_rate
        per_skill.append(ppo_update(args, skills[n], optimizers[n], policy_input(args, pick(obs, mask), pick(z, mask)),
                                    *(pick(t, mask) for t in samples), T * E // args.num_minibatches))
    for n, mask in groups(args, z):  # only now: the PPO ratio starts at 1 under the rollout's normaliser
        skills[n].obs_rms.update(policy_input(args, pick(obs, mask), pick(z, mask)))
    return {key: float(np.mean([s[key] for s in per_skill])) for key in per_skill[0]}


def train_iteration(args, training, envs, views, episodes, writer):
    """One PPO iteration (the inner loop of Algorithm 1): collect, reward, advantages, PPO update of every
    network that acted, then the learned reward model on the latest samples."""
    t0 = time.time()
    rollout = collect_rollout(args, training, envs, views, episodes)
    t1 = time.time()
    T, E = rollout.env_rewards.shape
    z, dones = rollout.z.flatten(), rollout.terminated | rollout.truncated
    obs_policy, next_policy = (o[..., views.policy].flatten(0, 1) for o in (rollout.obs, rollout.next_obs))
    obs_model, next_model = (o[..., views.model].flatten(0, 1) for o in (rollout.obs, rollout.next_obs))
    with torch.no_grad():
        reward = training.reward_model.reward(obs_model, next_model, z, rollout.env_rewards.flatten())
    scaled = scale_rewards(args, training.skills, reward.view(T, E), dones, rollout.z, episodes) \
        if args.normalize_reward else reward.view(T, E)
    t2 = time.time()
    stats = ppo_iteration(args, training.skills, training.skill_optimizers, rollout, obs_policy, next_policy, scaled,
                          torch.as_tensor(episodes.obs[:, views.policy], device=training.device), episodes.z,
                          training.global_step)
    t3 = time.time()
    model_loss = training.reward_model.fit(obs_model, next_model, z, dones)
    if model_loss is not None:
        stats["model_loss"] = model_loss
    training.global_step += T * E
    record_visitation(args, training, next_model, z)
    stats.update(intrinsic_reward=reward.mean().item(), time_rollout=t1 - t0, time_reward=t2 - t1, time_ppo=t3 - t2,
                 time_model=time.time() - t3)  # seconds of each part of the iteration
    prefix = f"skill_{int(z[0])}" if algorithm(args).schedule == "recurrent" else "skills"
    for key, value in stats.items():
        writer.add_scalar(f"{prefix}/{key}", value, training.global_step)
    finished = np.array(episodes.finished, dtype=np.float64).reshape(-1, 2)  # (return, length) per episode
    stats["episodic_return"] = float(finished[:, 0].mean()) if len(finished) else float("nan")
    if len(finished):  # one mean per iteration, not one event per episode
        writer.add_scalar("charts/episodic_return", stats["episodic_return"], training.global_step)
        writer.add_scalar("charts/episodic_length", float(finished[:, 1].mean()), training.global_step)
    episodes.finished = []
    return stats


# ----------------------------------------------------------------------------- the training schedules
VISITATION_BINS = 50  # resolution of the record of where each skill went during training (Figure 1a)
PROGRESS = ("round", "skill", "global_step", "initialised", "elapsed", "visitation")  # checkpointed


@dataclass
class Training:
    """Everything a run learns, and where in Algorithm 1 it stands: the checkpoint saves all of it."""
    skills: list  # pi_1..pi_N as Skill networks (one shared Skill for DIAYN and DADS)
    reward_model: RewardModel  # the RND pair of each skill (ReST), or the one discriminator / skill-dynamics model
    skill_optimizers: list
    visitation: np.ndarray  # [N, 50, 50] training positions per skill (mazes)
    device: torch.device
    round: int = 0  # the round and the skill (parallel schedule: the block of M iterations) trained next
    skill: int = 0
    global_step: int = 0
    initialised: bool = False  # Algorithm 1's initial RND phase is done
    elapsed: float = 0.0  # seconds of training, over every resume


def new_training_state(args, views, action_space, device):
    """Algorithm 1's initialisation: every skill is a copy of ONE random policy and every RND pair a copy of ONE
    random (target, predictor) pair. The baselines: one shared network (or N), one discriminator / dynamics model."""
    shared = algorithm(args).shared
    skill = Skill(views.policy_dim + (args.num_skills if shared else 0), action_space, args.hidden,
                  args.actor_init_std).to(device)
    skills = [skill] if shared else [copy.deepcopy(skill) for _ in range(args.num_skills)]
    return Training(skills=skills, reward_model=algorithm(args).reward_model(args, views.model_dim, device),
                    skill_optimizers=[torch.optim.Adam(s.parameters(), lr=args.learning_rate, eps=1e-5, fused=True)
                                      for s in skills],  # fused: one kernel per step instead of one per tensor
                    visitation=np.zeros((args.num_skills, VISITATION_BINS, VISITATION_BINS), np.int64), device=device)


def record_visitation(args, training, positions, z):
    """Count each skill's training positions on a fine grid (mazes): Figure 1a, beside the converged skills' 1b."""
    if env_family(args.env_id) == "maze":
        cells = mazes.cells_of(positions.cpu().numpy(), VISITATION_BINS)
        np.add.at(training.visitation, (z.cpu().numpy(), cells[:, 0], cells[:, 1]), 1)


def start_block(args, training, envs, views, block, skill=None):
    """Fresh episodes for one block of training, from the block's own seed. `skill`: every env plays it for the
    whole block (recurrent schedule, initial RND phase); None: each episode draws z ~ p(z) (parallel schedule), on
    the CPU as act's noise, whose generator the checkpoint keeps: --resume draws the same skills on any device."""
    obs, _ = envs.reset(seed=seed_of(args, "block", block))
    E, device = args.num_envs, training.device
    z = torch.randint(args.num_skills, (E,)).to(device) if skill is None else torch.full((E,), skill, device=device)
    return Episodes(obs=views.encode(obs), z=z, draw_skills=skill is None, running_return=torch.zeros(E, device=device))


def initial_rnd_phase(args, training, envs, views):
    """Algorithm 1, first loop: each skill collects on-policy samples and fits its predictor."""
    for i in range(args.num_skills):
        rollout = collect_rollout(args, training, envs, views, start_block(args, training, envs, views, -1 - i, i))
        obs, next_obs = (o[..., views.model].flatten(0, 1) for o in (rollout.obs, rollout.next_obs))
        training.reward_model.fit(obs, next_obs, rollout.z.flatten(), rollout.terminated | rollout.truncated)
        training.global_step += args.num_envs * args.num_steps
        record_visitation(args, training, next_obs, rollout.z.flatten())


def train(args, training, envs, views, run_dir, writer):
    """Algorithm 1: the initial RND phase, then round after round, skill i = 1..N, M PPO iterations each. The
    parallel schedule runs the same loops with every skill acting and learning in every iteration: its round of N
    blocks of M iterations spends a ReST round's steps. Loops start where a resumed run stopped, end with the budget."""
    started = time.time() - training.elapsed
    if not training.initialised:
        save_checkpoint(args, training, run_dir)  # a run killed in the initial phase restarts it exactly
        if algorithm(args).initial_phase:
            initial_rnd_phase(args, training, envs, views)
        training.initialised = True
        save_checkpoint(args, training, run_dir)
    batch, N, M = args.num_envs * args.num_steps, args.num_skills, args.epochs_per_skill
    iterations = (args.total_timesteps - (N * batch if algorithm(args).initial_phase else 0)) // batch
    result = None
    for round in range(training.round, -(-iterations // (N * M))):
        for i in range(training.skill if round == training.round else 0, N):
            if training.global_step + batch > args.total_timesteps:
                break  # the budget ends inside this round
            skill = i if algorithm(args).schedule == "recurrent" else None  # parallel: every skill, each its own z
            what = f"skill {i}" if skill is not None else f"block {i}"
            episodes = start_block(args, training, envs, views, round * N + i, skill)
            trained = (training.skills + training.reward_model.networks if skill is None  # those that learn here
                       else [training.skills[i], *training.reward_model.learning(i)])
            for _ in range(M):
                if training.global_step + batch > args.total_timesteps:
                    break
                stats = train_iteration(args, training, envs, views, episodes, writer)
                check_finite(stats, trained, f"round {round}, {what}", run_dir)
            training.elapsed = time.time() - started  # the block is done: progress, evaluation, checkpoint
            sps = int(training.global_step / max(training.elapsed, 1e-9))
            print(f"round {round} {what} steps {training.global_step} SPS {sps} reward {stats['intrinsic_reward']:.3f}"
                  + (f" return {stats['episodic_return']:.1f}"
                     if isinstance(training.reward_model, EnvironmentReward) else "")
                  + f" left {(args.total_timesteps - training.global_step) / max(sps, 1):.0f}s", flush=True)
            writer.add_scalar("charts/SPS", sps, training.global_step)
            training.round, training.skill = (round + 1, 0) if i == N - 1 else (round, i + 1)
            if training.skill == 0 and training.round % args.eval_every_rounds == 0:  # a round's end
                result = evaluate(args, training, views, run_dir, writer)
            save_checkpoint(args, training, run_dir)  # after evaluating: a run killed while evaluating does it again
    if result is None or result["env_steps"] != training.global_step:
        result = evaluate(args, training, views, run_dir, writer)
    return result


# ----------------------------------------------------------------------------- evaluation
@torch.no_grad()
def rollout_skills(args, training, views, rollouts, generator, greedy=False):
    """`rollouts` episodes of every skill; per skill a list of (T+1, obs) trajectories and returns."""
    envs, device = make_envs(args, rollouts), training.device
    trajectories, returns = [], []
    for i in range(args.num_skills):
        obs = views.encode(envs.reset(seed=seed_of(args, "evaluation", i))[0])
        paths, totals = [[o] for o in obs], np.zeros(rollouts)
        alive, z = np.ones(rollouts, bool), torch.full((rollouts,), i, device=device)
        while alive.any():
            raw, reward, terminated, truncated, info = envs.step(act(
                args, training.skills, torch.as_tensor(obs[:, views.policy], device=device), z, generator, greedy)[3])
            obs = views.encode(raw)
            real = views.real_next(obs, info)
            for k in np.flatnonzero(alive):
                paths[k].append(real[k])
            totals += reward * alive
            alive &= ~(terminated | truncated)
        trajectories.append([np.array(p) for p in paths])
        returns.append(totals.tolist())
    envs.close()
    return trajectories, returns


def evaluate(args, training, views, run_dir, writer=None, overrides=None):
    """The paper's metrics, `eval_repeats` times (SC from 1 rollout per skill, MI from `eval_rollouts`, on a bins x bins
    grid), actions from a generator seeded by --seed; writes eval.json (overrides: what --eval changed), the figure."""
    generator = torch.Generator().manual_seed(seed_of(args, "evaluation actions"))
    family, row = env_family(args.env_id), algorithm(args)
    result = dict(algo=args.algo, skill_nets="shared" if row.shared else "independent", schedule=row.schedule,
                  round=training.round, env_steps=training.global_step)
    if family == "gridworld":
        paths = [t[0].argmax(-1).tolist() for t in rollout_skills(args, training, views, 1, generator, greedy=True)[0]]
        result.update(greedy_paths=paths, state_coverage=len({s for p in paths for s in p}) / views.size)
    elif family == "maze":
        maze = maze_of(args)
        repeats = [[[path[:, :2] for path in paths] for paths in
                    rollout_skills(args, training, views, args.eval_rollouts, generator)[0]]
                   for _ in range(args.eval_repeats)]
        result.update(mazes.evaluation(repeats, maze, args.bins))
        write_atomically(os.path.join(run_dir, "training_visitation.npy"), lambda f: np.save(f, training.visitation))
        ax = mazes.plot_skills(maze, repeats[-1],
                               title=f"{row.label} on {args.env_id}: SC {result['state_coverage']:.2f}, "
                                     f"MI {result['mutual_information']:.2f}")
        write_atomically(os.path.join(run_dir, "skills.png"),
                         lambda f: ax.figure.savefig(f, format="png", dpi=150, bbox_inches="tight"))
    else:
        trajectories, returns = rollout_skills(args, training, views, 3, generator)
        planar = views.positions == 1  # the model view keeps the position first: x (Ant: x and y)
        result.update(robots.metrics(trajectories, returns, planar))
        ax = robots.plot_positions(trajectories, planar, f"{row.label} on {args.env_id}: x coverage "
                                                         f"{result['x_coverage']} cells")
        write_atomically(os.path.join(run_dir, "x_position.png"),
                         lambda f: ax.figure.savefig(f, format="png", dpi=100, bbox_inches="tight"))
        if args.capture_video:
            record_videos(args, training, views, os.path.join(run_dir, "videos"))
    result["code_paths"] = code_paths.in_use()
    if args.maze:
        result["maze"] = args.maze
    if overrides:
        result["evaluation_overrides"] = overrides
    write_evaluation(run_dir, result, history=writer is not None)  # training's evaluations: eval_history.jsonl too
    for key in ("state_coverage", "mutual_information", "x_coverage", "xy_coverage"):
        if writer is not None and key in result:
            writer.add_scalar(f"eval/{key}", result[key], training.global_step)
    print("eval", json.dumps({k: v for k, v in result.items() if not isinstance(v, list)}), flush=True)
    return result


@torch.no_grad()
def skill_episode(args, training, views, env, skill, generator, record):
    """One episode of `skill` in one env (so that every step is this skill's), from the skill's video seed, its
    noise drawn from `generator`: the list of record(env) after the reset and after every step."""
    obs, _ = env.reset(seed=seed_of(args, "video", skill))
    seen, done, z = [record(env)], False, torch.full((1,), skill, device=training.device)
    while not done:
        obs_t = torch.as_tensor(views.encode(obs[None])[:, views.policy], device=training.device)
        obs, _, terminated, truncated, _ = env.step(act(args, training.skills, obs_t, z, generator)[3][0])
        seen.append(record(env))
        done = terminated or truncated
    return seen


def record_videos(args, training, views, folder):
    """One episode of every skill, rendered off-screen, as videos/skill_<i>.mp4, with its own seeded generator."""
    generator = torch.Generator().manual_seed(seed_of(args, "video actions"))
    env = gym.make(args.env_id, render_mode="rgb_array", **{POSITIONS: False})
    robots.write_videos(env, folder, [functools.partial(skill_episode, args, training, views, env, i, generator)
                                      for i in range(args.num_skills)])
    env.close()


# ----------------------------------------------------------------------------- checkpoints (run folders: runs.py)
def save_checkpoint(args, training, run_dir):
    """All networks, normalisers, optimisers, progress and random states (runs.write_checkpoint)."""
    write_checkpoint(run_dir, dataclasses.asdict(args), training.skills + training.reward_model.networks,
                     training.skill_optimizers + training.reward_model.optimizers,
                     {key: getattr(training, key) for key in PROGRESS})


def setup(args, num_envs, device, payload=None, run_dir=None, resume=False):
    """A run's envs, observation views and Training; from a checkpoint's payload, its networks, normalisers,
    optimisers (none in an evaluation-only checkpoint), progress and (to resume) its random states."""
    envs = make_envs(args, num_envs)
    views = Views(args.env_id, envs.single_observation_space)
    training = new_training_state(args, views, envs.single_action_space, device)
    if payload is not None:
        restore_checkpoint(run_dir, payload, training, training.skills + training.reward_model.networks,
                           training.skill_optimizers + training.reward_model.optimizers, PROGRESS, resume)
    return envs, views, training


def load_run(run_dir, device="cpu"):
    """A saved run, ready to act (act, rollout_skills): its Args, Training and Views."""
    args, payload = load_checkpoint(run_dir, Args, PROGRESS)
    args = resolve_args(args)
    envs, views, training = setup(args, 1, torch.device(device), payload, run_dir)
    envs.close()
    return args, training, views


def init_from_skill(args, training):
    """--init-from: PPO's network starts as skill --init-skill of a saved run (runs.skill_to_start_from)."""
    saved, source, _ = load_run(args.init_from)
    training.skills[0].load_state_dict(skill_to_start_from(source.skills, args.init_skill, saved.num_skills,
                                                           algorithm(saved).shared, training.skills[0]))


# ----------------------------------------------------------------------------- main
def main(args, given=None):
    """Train a new run, --resume a saved one or --eval it; returns the last evaluation (given: the flags typed)."""
    payload, overrides = None, {}
    if args.eval or args.resume:  # the saved run's Args, checkpoint, and --eval's changed settings
        args, payload, overrides = saved_run(args, given, PROGRESS)
    args = resolve_args(args)
    run_dir = args.eval or args.resume or run_folder(args.runs_dir, args.run_name)
    if args.init_from and payload is None:
        check_init_from(args, load_checkpoint(args.init_from, Args, PROGRESS)[0])
    lock = open_run_folder(run_dir, new_run=payload is None, overwrite=args.overwrite)
    try:
        device = torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")
        if args.cuda and device.type != "cuda":
            print("warning: --cuda given but CUDA is not available; running on the CPU", file=sys.stderr)
        code_paths.settle()  # one torch thread; a note where the code paths are not the fixed ones
        random.seed(args.seed)
        np.random.seed(args.seed)
        torch.manual_seed(args.seed)
        envs, views, training = setup(args, args.num_envs, device, payload, run_dir, resume=bool(args.resume))
        if args.eval:
            return evaluate(args, training, views, run_dir, overrides=overrides)
        if args.init_from and payload is None:
            init_from_skill(args, training)
        from torch.utils.tensorboard import SummaryWriter
        writer = SummaryWriter(run_dir)
        if payload is None:
            writer.add_text("hyperparameters", "|param|value|\n|-|-|\n" + "\n".join(
                f"|{k}|{v}|" for k, v in dataclasses.asdict(args).items()))
        result = train(args, training, envs, views, run_dir, writer)
        writer.close()
        envs.close()
        return result
    finally:
        os.close(lock)  # the lock goes here, or with the process if it dies


if __name__ == "__main__":
    main(parse(Args, sys.argv[1:]), given=typed_flags(sys.argv[1:], Args.__annotations__))
