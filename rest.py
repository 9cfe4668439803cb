"""Recurrent Skill Training (ReST), one file, read top to bottom as Algorithm 1 of
"Unsupervised Skill Discovery via Recurrent Skill Training" (NeurIPS 2022), with the parallel
baselines it is compared against (DIAYN, DADS, and their independent-network variants).

    python rest.py --env-id DoorMaze-v0                      # ReST on the paper's 2D navigation
    python rest.py --env-id DoorMaze-v0 --algo diayn         # DIAYN (--skill-nets independent: DIAYN-i)
    python rest.py --env-id Hopper-v4                        # MuJoCo locomotion
    python rest.py --env-id GridWorld2x2-v0 --num-skills 2   # the 2x2 world of Section 3
    python rest.py --eval runs/<run>                         # reload a checkpoint, evaluate again
    python rest.py --resume runs/<run>                       # continue a killed run

Sections, in order: arguments, environments, networks (skill policy, RND pair, baseline models),
intrinsic rewards (Eq. 7 for ReST, Eq. 3 for DIAYN, Eq. 4 for DADS), PPO with GAE, the training
schedules (recurrent for ReST, parallel for the baselines), evaluation, checkpoints, main.
"""

import copy
import dataclasses
import json
import math
import os
import random
import sys
import time
from dataclasses import dataclass
from typing import Literal, Optional

if sys.platform.startswith("linux") and not os.environ.get("DISPLAY"):
    os.environ.setdefault("MUJOCO_GL", "egl")  # headless MuJoCo rendering for --capture-video (or osmesa)

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F
import tyro
from torch.distributions import Categorical, Normal

import gridworld  # noqa: F401  (registers GridWorld2x2-v0 and GridWorld-v0)
import mazes  # registers DoorMaze-v0, CenterMaze-v0, 4RoomMaze-v0, 9RoomMaze-v0


# ----------------------------------------------------------------------------- arguments
@dataclass
class Args:
    env_id: str = "DoorMaze-v0"
    """a maze (DoorMaze-v0, CenterMaze-v0, 4RoomMaze-v0, 9RoomMaze-v0), MuJoCo (Hopper-v4,
    HalfCheetah-v4, Walker2d-v4, or their v5) or the grid world (GridWorld2x2-v0)"""
    algo: Literal["rest", "diayn", "dads", "ppo"] = "rest"
    """rest: Algorithm 1; diayn / dads: the paper's parallel baselines; ppo: one policy on the
    environment's own reward (a check of the PPO inside; --num-skills is then 1)"""
    skill_nets: Optional[Literal["independent", "shared"]] = None
    """independent: one network per skill (ReST, DIAYN-i, DADS-i); shared: one skill-conditioned
    network with a one-hot z input (DIAYN, DADS). Default: independent for rest and ppo, shared
    for diayn and dads, as in the paper"""
    schedule: Optional[Literal["recurrent", "parallel"]] = None
    """recurrent: one skill at a time (ReST); parallel: all skills every iteration (the
    baselines). Default: recurrent for rest, parallel otherwise; '--algo rest --schedule
    parallel' is the ablation with ReST's reward and the baselines' schedule"""
    seed: int = 1
    """seed of torch, numpy, random and the environments"""
    run_name: Optional[str] = None
    """folder under runs/ (default: {env_id}__{algo}__{seed})"""
    cuda: bool = False
    """run the networks on CUDA if available"""
    threads: int = 1
    """torch CPU threads: 1 is fastest for these small networks (2.3x faster than 2 on this 2-core
    machine when it is busy) and keeps runs side by side from fighting over cores"""
    resume: Optional[str] = None
    """continue the run saved in this folder (with its own arguments)"""
    eval: Optional[str] = None
    """only evaluate the checkpoint in this folder and write its eval.json again"""
    capture_video: bool = False
    """MuJoCo: with every evaluation, one episode of every skill as runs/<run>/videos/skill_<i>.mp4
    (headless: MUJOCO_GL=egl, the default here without a display, or osmesa)"""

    num_skills: int = 10
    """N, the number of skills"""
    epochs_per_skill: Optional[int] = None
    """M, PPO iterations of one skill before the next one is trained; the parallel schedule
    checkpoints every M iterations (default: per env family, see PRESETS)"""
    alpha: Optional[float] = None
    """temperature of the soft minimum of Eq. 7 (default: per env family; the authors' code: 10)"""
    hard_min: bool = False
    """use the hard minimum of Eq. 6 instead of Eq. 7"""
    total_timesteps: Optional[int] = None
    """environment steps over all skills, ReST's initial RND phase included (default: per env family)"""

    rnd_error: Literal["sum", "mean"] = "sum"
    """'sum': the paper's squared norm ||f^(s) - f(s)||^2; 'mean': the authors' mean over outputs"""
    rnd_output_dim: int = 16
    """k, the dimension of the RND target's output"""
    rnd_frequency: Optional[float] = None
    """scale of the RND target's random input weights: a high frequency keeps the target hard to
    distil away from the data it is fitted on (default: per env family)"""
    model_hidden: int = 64
    """width of the learned reward models (RND predictor, DIAYN discriminator, DADS dynamics)"""
    model_learning_rate: Optional[float] = None
    """Adam learning rate of the learned reward models (default: per env family)"""
    model_steps: Optional[int] = None
    """full-batch steps per update of the learned reward model on the latest rollout (Eq. 5 for
    ReST's predictor; DIAYN's discriminator; DADS's skill dynamics) (default: per env family)"""

    num_envs: Optional[int] = None
    """parallel environments of one rollout"""
    num_steps: Optional[int] = None
    """steps per environment of one rollout (one PPO iteration = num_envs * num_steps steps)"""
    learning_rate: float = 3e-4
    """Adam learning rate of policy and value"""
    anneal_lr: bool = False
    """anneal the policy learning rate linearly to 0 over the run"""
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_minibatches: Optional[int] = None
    update_epochs: Optional[int] = None
    """passes over one rollout per PPO update"""
    norm_adv: bool = True
    clip_coef: float = 0.2
    clip_vloss: bool = True
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    hidden: Optional[int] = None
    """width of the two hidden layers of policy and value"""
    actor_init_std: Optional[float] = None
    """orthogonal-init scale of the policy's last layer: CleanRL's 0.01 starts near-uniform; a
    large scale starts a near-deterministic random policy, whose first rollouts are single paths
    as in Section 3's grid world (default: per env family)"""
    normalize_reward: bool = True
    """scale rewards by a running std of the discounted return (as CleanRL's NormalizeReward)"""

    eval_every_rounds: int = 5
    """evaluate (eval.json and the figure) every this many rounds, and at the end"""
    eval_rollouts: int = 20
    """rollouts per skill for the mutual information (the paper: 20; state coverage uses 1)"""
    eval_repeats: int = 3
    """the metrics are computed this many times per model (the paper: 3)"""
    bins: int = mazes.DEFAULT_BINS
    """cells per side of the metric grid over a maze"""


# Every value the paper leaves out, per environment family, in one place (the README says why).
# Sources: CleanRL's PPO (num_steps 2048, 32 minibatches, 10 epochs, 64x64 nets for MuJoCo), the
# authors' code (alpha 10, 80 RND steps), and our measurements (everything marked "ours").
PRESETS = {
    "maze": dict(
        total_timesteps=2_000_000,  # ours: about a minute here, 12 rounds of 10 skills
        epochs_per_skill=5,  # ours: M; the paper's Figure 3 shows M = 2, the authors' code 20
        alpha=1.0,  # ours: errors are ~0.3 where a skill went and ~30 elsewhere: alpha 1 keeps both in range
        rnd_frequency=3.0,  # ours: the RND error contrast (README, implementation detail 4)
        model_steps=10, model_learning_rate=3e-3,  # ours: about 100x contrast, 30 ms per update
        # ours: 64 envs x 50 steps (one whole DoorMaze episode per rollout): per-step overhead halves
        num_envs=64, num_steps=50, num_minibatches=4, update_epochs=4, hidden=64, actor_init_std=0.01),
    "mujoco": dict(
        total_timesteps=1_000_000, epochs_per_skill=5,
        alpha=10.0, model_steps=80,  # the authors' code
        rnd_frequency=1.0, model_learning_rate=1e-3,
        # ours: CleanRL's 2048 samples and 10 epochs per PPO iteration, from 8 envs x 256 steps
        # (one policy forward per 8 env steps) in minibatches of 256 (80 gradient steps instead of
        # 320; the authors' code takes 20 full-batch policy steps per 10,000 samples): benchmarks/mujoco_sps.py
        num_envs=8, num_steps=256, num_minibatches=8, update_epochs=10, hidden=64,
        actor_init_std=0.01),  # CleanRL
    "gridworld": dict(
        total_timesteps=20_000, epochs_per_skill=4, alpha=1.0, rnd_frequency=1.0, model_steps=50,
        model_learning_rate=1e-3, num_envs=64, num_steps=2, num_minibatches=2, update_epochs=4, hidden=32,
        # ours: near-deterministic first rollouts, as Section 3 assumes; from a near-uniform policy
        # the 64 first rollouts visit all 4 states, every RND error is ~0 and nothing is learnt
        actor_init_std=3.0),
}
MUJOCO_IDS = [f"{name}-v{v}" for name in ("Hopper", "HalfCheetah", "Walker2d") for v in (4, 5)]
MAZE_IDS = [f"{name}-v0" for name in mazes.MAZES]
GRID_IDS = ["GridWorld2x2-v0"]


def fail(message):
    """One clear line and exit status 2, as for any bad command-line value."""
    print(f"rest.py: error: {message}", file=sys.stderr)
    sys.exit(2)


def env_family(env_id):
    if env_id in MAZE_IDS:
        return "maze"
    if env_id in MUJOCO_IDS:
        return "mujoco"
    if env_id in GRID_IDS:
        return "gridworld"
    fail(f"unknown --env-id {env_id!r}; known: {', '.join(MAZE_IDS + MUJOCO_IDS + GRID_IDS)}")


def resolve_args(args):
    """Fill the per-family defaults and reject bad values with one line naming them."""
    for key, value in PRESETS[env_family(args.env_id)].items():
        if getattr(args, key) is None:
            setattr(args, key, value)
    if args.skill_nets is None:
        args.skill_nets = "independent" if args.algo in ("rest", "ppo") else "shared"
    if args.schedule is None:
        args.schedule = "recurrent" if args.algo in ("rest", "ppo") else "parallel"
    if args.algo == "ppo":
        args.num_skills, args.schedule = 1, "recurrent"
    elif args.num_skills < 2:
        fail(f"--num-skills must be at least 2, got {args.num_skills}")
    if args.algo in ("diayn", "dads") and args.schedule != "parallel":
        fail(f"--algo {args.algo} trains its skills in parallel; --schedule {args.schedule} is only for rest")
    if args.algo in ("rest", "ppo") and args.skill_nets == "shared":
        fail(f"--algo {args.algo} gives every skill its own network; --skill-nets shared is for diayn and dads")
    if args.capture_video and env_family(args.env_id) != "mujoco":
        fail(f"--capture-video renders MuJoCo envs; {args.env_id} draws its skills in skills.png instead")
    if args.run_name is None:
        args.run_name = f"{args.env_id}__{args.algo}__{args.seed}"
    for key in ("learning_rate", "model_learning_rate", "actor_init_std", "alpha"):
        if not getattr(args, key) > 0:
            fail(f"--{key.replace('_', '-')} must be > 0, got {getattr(args, key)}")
    if args.seed < 0:
        fail(f"--seed must be >= 0 (numpy's seeds are), got {args.seed}")
    for key in ("total_timesteps", "epochs_per_skill", "num_envs", "num_steps", "num_minibatches",
                "update_epochs", "model_steps", "eval_rollouts", "eval_repeats", "bins",
                "eval_every_rounds", "hidden", "model_hidden", "rnd_output_dim", "threads"):
        if getattr(args, key) <= 0:
            fail(f"--{key.replace('_', '-')} must be positive, got {getattr(args, key)}")
    batch = args.num_envs * args.num_steps
    if args.num_minibatches > batch:
        fail(f"--num-minibatches {args.num_minibatches} is more than the {batch} samples of one rollout "
             f"(--num-envs x --num-steps)")
    if args.total_timesteps < (args.num_skills + 1) * batch:
        fail(f"--total-timesteps {args.total_timesteps} is below one rollout per skill plus one "
             f"PPO iteration: {(args.num_skills + 1) * batch}")
    return args


# ----------------------------------------------------------------------------- environments
def make_envs(args, num_envs):
    """A vector of envs with same-step autoreset: on the step an episode ends, `obs` is already
    the next episode's first observation and infos['final_obs'] holds the real last one."""
    family = env_family(args.env_id)
    if family == "maze":
        return gym.make_vec(args.env_id, num_envs=num_envs)  # mazes.py's natively batched env
    kwargs = {"exclude_current_positions_from_observation": False} if family == "mujoco" else {}
    return EnvLoop([gym.make(args.env_id, **kwargs) for _ in range(num_envs)])


class EnvLoop:
    """gym.make envs stepped one after the other, as gymnasium's SyncVectorEnv with
    autoreset_mode SAME_STEP steps them (reset(seed=s) seeds env k with s + k; an ended episode
    is reset at once, infos['final_obs'] / infos['_final_obs'] hold its last observation), the
    same numbers, without SyncVectorEnv's generic batching of spaces and infos: about 8% of
    training time at the MuJoCo defaults (benchmarks/mujoco_sps.py). Other infos are dropped."""

    def __init__(self, envs):
        self.envs, self.num_envs = envs, len(envs)
        self.single_observation_space, self.single_action_space = envs[0].observation_space, envs[0].action_space

    def reset(self, seed=None):
        return np.stack([env.reset(seed=None if seed is None else seed + k)[0] for k, env in enumerate(self.envs)]), {}

    def step(self, actions):
        rewards, terminated, truncated = np.zeros(self.num_envs), np.zeros(self.num_envs, bool), np.zeros(self.num_envs, bool)
        observations, final = [], {}
        for k, (env, action) in enumerate(zip(self.envs, actions)):
            obs, rewards[k], terminated[k], truncated[k], _ = env.step(action)
            if terminated[k] or truncated[k]:
                final[k], (obs, _) = obs, env.reset()
            observations.append(obs)
        observations, infos = np.stack(observations), {}
        if final:
            infos["final_obs"] = np.empty(self.num_envs, dtype=object)
            infos["_final_obs"] = np.isin(np.arange(self.num_envs), list(final))
            for k, obs in final.items():
                infos["final_obs"][k] = obs
        return observations, rewards, terminated, truncated, infos

    def close(self):
        for env in self.envs:
            env.close()


class Views:
    """Which part of an observation the policy sees and which the reward models see.
    Mazes: policy (x, y, vx, vy), reward models (x, y): coverage is measured in x-y.
    MuJoCo: the reward models see the x position, the policy does not (the authors' code).
    Grid world: both see the one-hot state."""

    def __init__(self, family, space):
        self.discrete = isinstance(space, gym.spaces.Discrete)
        self.size = int(space.n) if self.discrete else space.shape[0]
        self.policy = {"maze": slice(0, 4), "mujoco": slice(1, self.size)}.get(family, slice(0, self.size))
        self.model = {"maze": slice(0, 2)}.get(family, slice(0, self.size))

    def encode(self, obs):
        obs = np.asarray(obs)
        if self.discrete:
            return np.eye(self.size, dtype=np.float32)[obs.astype(np.int64)]
        return obs.astype(np.float32)

    def real_next(self, next_obs, info):
        """s_{t+1} as it really was: the final observation where an episode just ended."""
        real = next_obs.copy()
        if "_final_obs" in info and info["_final_obs"].any():
            mask = info["_final_obs"]
            real[mask] = self.encode(np.stack(info["final_obs"][mask]))
        return real


# ----------------------------------------------------------------------------- networks
def layer_init(layer, std=np.sqrt(2), bias_const=0.0):
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias_const)
    return layer


def mlp(inputs, hidden, outputs):
    """The learned reward models' network: two ReLU hidden layers."""
    return nn.Sequential(nn.Linear(inputs, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU(),
                         nn.Linear(hidden, outputs))


class RunningMeanStd(nn.Module):
    """Running mean and variance (parallel-variance update); buffers, so checkpoints keep them."""

    def __init__(self, shape):
        super().__init__()
        self.register_buffer("mean", torch.zeros(shape))
        self.register_buffer("var", torch.ones(shape))
        self.register_buffer("count", torch.tensor(1e-4))

    def update(self, x):
        if x.shape[0] == 0:
            return
        batch_mean, batch_var, n = x.mean(0), x.var(0, unbiased=False), x.shape[0]
        delta, total = batch_mean - self.mean, self.count + n
        self.mean += delta * n / total
        self.var.copy_((self.var * self.count + batch_var * n + delta**2 * self.count * n / total) / total)
        self.count.fill_(total)

    def normalize(self, x, clip=10.0):
        return torch.clamp((x - self.mean) / torch.sqrt(self.var + 1e-8), -clip, clip)


LOG_SQRT_2PI = 0.5 * math.log(2 * math.pi)


class Skill(nn.Module):
    """A skill's policy and value networks (pi_i), with its observation normaliser and return
    statistics: everything one skill learns lives here, so one skill can change while the
    others stay fixed. With --skill-nets shared, one Skill sees (obs, one-hot z) for every z."""

    def __init__(self, obs_dim, action_space, hidden, actor_init_std):
        super().__init__()
        self.obs_rms = RunningMeanStd(obs_dim)
        self.return_rms = RunningMeanStd(())
        self.discrete = isinstance(action_space, gym.spaces.Discrete)
        out = int(action_space.n) if self.discrete else action_space.shape[0]
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, 1), std=1.0))
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_dim, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, hidden)), nn.Tanh(),
            layer_init(nn.Linear(hidden, out), std=actor_init_std))
        if not self.discrete:
            self.actor_logstd = nn.Parameter(torch.zeros(1, out))
            self.register_buffer("action_low", torch.as_tensor(action_space.low, dtype=torch.float32))
            self.register_buffer("action_high", torch.as_tensor(action_space.high, dtype=torch.float32))

    def value(self, obs):
        return self.critic(self.obs_rms.normalize(obs)).squeeze(-1)

    def distribution(self, obs, normalized=False):
        logits = self.actor(obs if normalized else self.obs_rms.normalize(obs))
        if self.discrete:  # argument validation off: it costs more than the small networks here
            return Categorical(logits=logits, validate_args=False)
        return Normal(logits, self.actor_logstd.expand_as(logits).exp(), validate_args=False)

    def act(self, obs, generator=None, greedy=False):
        """Action (sampled, or the mode), its log-probability and the value, normalising once
        (evaluation; training rollouts act through ActingCopy, the same computation in numpy).
        A Gaussian action is mean + std * eps, its log-probability written out from eps."""
        x = self.obs_rms.normalize(obs)
        value = self.critic(x).squeeze(-1)
        if self.discrete:
            dist = self.distribution(x, normalized=True)
            if greedy:
                a = dist.probs.argmax(-1)
            else:  # drawn on the CPU (a seeded evaluation generator is a CPU one)
                a = torch.multinomial(dist.probs.cpu(), 1, generator=generator).squeeze(-1).to(x.device)
            return a, dist.log_prob(a), value
        mean = self.actor(x)
        if greedy:
            return mean, (-self.actor_logstd - LOG_SQRT_2PI).sum(-1).expand(len(x)), value
        eps = torch.randn(mean.shape, generator=generator).to(x.device)
        return mean + self.actor_logstd.exp() * eps, (-0.5 * eps**2 - self.actor_logstd - LOG_SQRT_2PI).sum(-1), value

    def log_prob_entropy(self, x, action):
        """log pi(a|s) and the entropy of pi(.|s) at normalised observations x (the PPO update),
        the Gaussian's in closed form for the same reason as in act()."""
        if self.discrete:
            dist = self.distribution(x, normalized=True)
            return dist.log_prob(action), dist.entropy()
        mean, logstd = self.actor(x), self.actor_logstd
        logprob = (-0.5 * ((action - mean) / logstd.exp()) ** 2 - logstd - LOG_SQRT_2PI).sum(-1)
        return logprob, (0.5 + LOG_SQRT_2PI + logstd).sum(-1).expand(len(x))

    def env_action(self, action):
        """Actions as the environment takes them (continuous ones clipped to its box)."""
        if self.discrete:
            return action.cpu().numpy()
        return torch.max(torch.min(action, self.action_high), self.action_low).cpu().numpy()


class ActingCopy:
    """The networks that act in one rollout, frozen as numpy arrays (their weights are fixed for
    the whole rollout). Acting needs no gradients, and on a rollout's small batches (1 to 64 envs)
    numpy costs 2-4x less per step than torch's per-operation dispatch (benchmarks/act_speed.py).
    The layers of several networks are stacked, so N independent skills acting at once (the
    parallel schedule of DIAYN-i, DADS-i, ReST parallel) cost one batched matrix product per
    layer; each env then keeps the output of its own skill's network. eps is drawn by torch's
    generator as in Skill.act (one draw for all envs), so one network acts as its torch version
    does, up to rounding; evaluation acts with the torch networks themselves."""

    def __init__(self, args, skills, skill=None):
        """skill: the one skill every env acts with (the recurrent schedule), or None: each env's own."""
        self.discrete, self.one_hot = skills[0].discrete, np.eye(args.num_skills, dtype=np.float32)
        self.shared = args.skill_nets == "shared"
        self.single = not self.shared and skill is not None  # one network acts for every env
        nets = [skills[skill]] if self.single else skills

        def stack(get):
            return np.stack([get(net).detach().cpu().numpy() for net in nets])
        self.mean = stack(lambda s: s.obs_rms.mean)[:, None]
        self.std = stack(lambda s: torch.sqrt(s.obs_rms.var + 1e-8))[:, None]
        self.layers = {net: [(stack(lambda s: getattr(s, net)[k].weight).transpose(0, 2, 1),
                              stack(lambda s: getattr(s, net)[k].bias)[:, None]) for k in (0, 2, 4)]
                       for net in ("actor", "critic")}
        if not self.discrete:
            self.logstd = stack(lambda s: s.actor_logstd[0])
            self.low, self.high = skills[0].action_low.cpu().numpy(), skills[0].action_high.cpu().numpy()

    def forward(self, net, x):
        for k, (weight, bias) in enumerate(self.layers[net]):
            x = np.matmul(x, weight) + bias
            x = np.tanh(x) if k < 2 else x
        return x

    def act(self, obs, z, generator=None):
        """As Skill.act, env e with skill z[e]'s network: numpy (action, log-prob, value, env action)."""
        if self.shared:  # a shared network also sees the one-hot skill (policy_input)
            obs = np.concatenate([obs, self.one_hot[z]], 1)
        x = np.clip((obs[None] - self.mean) / self.std, -10.0, 10.0)  # [nets, E, obs], RunningMeanStd.normalize
        pick = (0, slice(None)) if self.single or self.shared else (z, np.arange(len(z)))
        out, value = self.forward("actor", x)[pick], self.forward("critic", x)[pick][:, 0]
        if self.discrete:
            dist = Categorical(logits=torch.from_numpy(out), validate_args=False)
            a = torch.multinomial(dist.probs, 1, generator=generator).squeeze(-1)
            return a.numpy(), dist.log_prob(a).numpy(), value, a.numpy()
        logstd = self.logstd[0 if self.single or self.shared else z]
        eps = torch.randn(out.shape, generator=generator).numpy()
        a = out + np.exp(logstd) * eps
        return a, (-0.5 * eps**2 - logstd - LOG_SQRT_2PI).sum(-1), value, np.minimum(np.maximum(a, self.low), self.high)


class RewardModel(nn.Module):
    """What fit_model needs of a learned reward model: its input statistics updated on the latest
    samples, then `loss(*fit_inputs(obs, next_obs, z))` minimised."""

    def update_statistics(self, obs, next_obs):
        self.obs_rms.update(next_obs)

    def fit_inputs(self, obs, next_obs, z):
        return obs, next_obs, z


class RNDPair(RewardModel):
    """A pair of RND networks (Section 3.2): a fixed random target f and a trained predictor f^.
    The target is a random-feature network s -> sin(W s + b) -> linear, W scaled by `frequency`:
    a smooth random target (low frequency) is distilled everywhere after a few updates on any
    data, and its error stops telling visited from unvisited states."""

    def __init__(self, obs_dim, hidden, output_dim, frequency, error):
        super().__init__()
        self.obs_rms = RunningMeanStd(obs_dim)
        self.error_kind = error
        self.target_in = nn.Linear(obs_dim, hidden)
        nn.init.normal_(self.target_in.weight, std=frequency)
        nn.init.uniform_(self.target_in.bias, -math.pi, math.pi)
        self.target_out = nn.Linear(hidden, output_dim)
        for p in (*self.target_in.parameters(), *self.target_out.parameters()):
            p.requires_grad_(False)
        self.predictor = mlp(obs_dim, hidden, output_dim)

    def rnd_error(self, obs):
        """||f^(s) - f(s)||^2 (the paper) or its mean over the k outputs (the authors' code)."""
        x = self.obs_rms.normalize(obs, clip=5.0)
        squared = (self.predictor(x) - self.target_out(torch.sin(self.target_in(x)))) ** 2
        return squared.sum(-1) if self.error_kind == "sum" else squared.mean(-1)

    @torch.no_grad()
    def fit_inputs(self, obs, states, z):
        """What Eq. 5 needs that stays fixed while fitting: the normalised states and f(s)."""
        x = self.obs_rms.normalize(states, clip=5.0)
        return x, self.target_out(torch.sin(self.target_in(x)))

    def loss(self, x, target):
        """Eq. 5, the mean of rnd_error() over the states of fit_inputs(), the fixed target computed once."""
        squared = (self.predictor(x) - target) ** 2
        return (squared.sum(-1) if self.error_kind == "sum" else squared.mean(-1)).mean()


class Discriminator(RewardModel):
    """DIAYN's learned discriminator q_phi(z|s) over the next state."""

    def __init__(self, obs_dim, num_skills, hidden):
        super().__init__()
        self.obs_rms = RunningMeanStd(obs_dim)
        self.net = mlp(obs_dim, hidden, num_skills)

    def log_q(self, obs, next_obs):
        """[B, N]: log q(z_j | s') for every skill j."""
        return F.log_softmax(self.net(self.obs_rms.normalize(next_obs)), -1)

    def loss(self, obs, next_obs, z):
        return F.nll_loss(self.log_q(obs, next_obs), z)


class SkillDynamics(RewardModel):
    """DADS's learned skill dynamics q_phi(s' - s | s, z): a unit-variance Gaussian over the
    normalised state change, its mean a function of (s, one-hot z)."""

    def __init__(self, obs_dim, num_skills, hidden):
        super().__init__()
        self.num_skills = num_skills
        self.obs_rms = RunningMeanStd(obs_dim)
        self.delta_rms = RunningMeanStd(obs_dim)
        self.net = mlp(obs_dim + num_skills, hidden, obs_dim)

    def log_q(self, obs, next_obs):
        """[B, N]: log q(s'-s | s, z_j) for every skill j."""
        x = self.obs_rms.normalize(obs)
        delta = self.delta_rms.normalize(next_obs - obs)
        B, N = x.shape[0], self.num_skills
        z = torch.eye(N, device=x.device).repeat(B, 1)
        mean = self.net(torch.cat([x.repeat_interleave(N, 0), z], -1)).view(B, N, -1)
        return Normal(mean, 1.0).log_prob(delta[:, None]).sum(-1)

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
    """ReST's reward of skill i for every next state s_{t+1} of a batch.
    errors: [N, B], row j = skill j's RND error ||f^_j(s_{t+1}) - f_j(s_{t+1})||^2.
    Only the OTHER skills j != i count: skill i's own RND never enters its reward."""
    return soft_min(torch.cat([errors[:skill], errors[skill + 1:]]), alpha, hard_min)


def soft_min(others, alpha, hard_min=False):
    """[B] reward from the other skills' errors [N-1, B]: Eq. 7, or Eq. 6 with hard_min."""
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


@torch.no_grad()
def all_rnd_errors(rnds, obs):
    """[N, B] errors of every skill's RND pair on the same states. A loop over the N pairs is the
    fastest of the three ways benchmarks/train_sps.py measures (loop, torch.func.vmap, one
    batched matrix product per layer over stacked weights)."""
    return torch.stack([rnd.rnd_error(obs) for rnd in rnds])


@torch.no_grad()
def intrinsic_reward(args, state, obs, next_obs, z):
    """The per-step reward of the algorithm, for flat batches of model views of s, s' and skills z."""
    if args.algo == "rest":
        skills = z.unique().tolist()
        if len(skills) == 1:  # one skill acted (the recurrent schedule): its own RND pair is not even run
            others = [rnd for j, rnd in enumerate(state["models"]) if j != skills[0]]
            return soft_min(all_rnd_errors(others, next_obs), args.alpha, args.hard_min)  # Eq. 7
        errors = all_rnd_errors(state["models"], next_obs)
        reward = torch.zeros(next_obs.shape[0], device=next_obs.device)
        for skill in skills:
            mask = z == skill
            reward[mask] = rest_reward(errors[:, mask], skill, args.alpha, args.hard_min)  # Eq. 7
        return reward
    log_q = state["models"][0].log_q(obs, next_obs)
    return diayn_reward(log_q, z) if args.algo == "diayn" else dads_reward(log_q, z)


def fit_model(model, optimizer, obs, next_obs, z, steps):
    """Fit a learned reward model on the latest on-policy samples: the RND predictor (Eq. 5),
    DIAYN's discriminator or DADS's skill dynamics, by `steps` full-batch Adam steps."""
    model.update_statistics(obs, next_obs)
    inputs = model.fit_inputs(obs, next_obs, z)
    for _ in range(steps):
        loss = model.loss(*inputs)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return loss.item()


def first_states(dones):
    """[T*E] mask of the s_t that no step of the rollout led to: the rollout's first state of
    every env and the first state of every episode that began during it."""
    return torch.cat([torch.ones_like(dones[:1]), dones[:-1]]).flatten()


def fit_models(args, state, obs, next_obs, z, first):
    """ReST: each skill's predictor on the states it visited, s_{t+1} and the s_t no step of the
    rollout led to (`first`: the rollout's and each episode's first state; the start state counts
    as visited, as in the grid world of Section 3.2). Baselines: the one shared model."""
    if args.algo == "rest":
        visited, skill = torch.cat([obs[first], next_obs]), torch.cat([z[first], z])
        losses = [fit_model(state["models"][s], state["model_optimizers"][s], None, visited[skill == s], None,
                            args.model_steps) for s in z.unique().tolist()]
        return float(np.mean(losses))
    return fit_model(state["models"][0], state["model_optimizers"][0], obs, next_obs, z, args.model_steps)


# ----------------------------------------------------------------------------- PPO with GAE
def groups(args, z):
    """(network index, mask of samples) pairs: one network per skill, or one for all."""
    if args.skill_nets == "shared":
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
    if args.skill_nets == "shared":
        return torch.cat([obs, F.one_hot(z, args.num_skills).float()], -1)
    return obs


@torch.no_grad()
def act(args, state, obs, z, generator=None, greedy=False):
    """Actions (sampled, or the mode), their log-probabilities and values, each env by its skill,
    with the torch networks (evaluation; the training rollout acts through an ActingCopy)."""
    z = z.to(obs.device)
    parts = [(mask, state["skills"][n].act(policy_input(args, pick(obs, mask), pick(z, mask)), generator, greedy))
             for n, mask in groups(args, z)]
    if parts[0][0] is None:
        action, logprobs, values = parts[0][1]
    else:
        a = parts[0][1][0]
        action = torch.zeros((len(z),) + a.shape[1:], dtype=a.dtype, device=obs.device)
        logprobs, values = torch.zeros(len(z), device=obs.device), torch.zeros(len(z), device=obs.device)
        for mask, (a, logprob, value) in parts:
            action[mask], logprobs[mask], values[mask] = a, logprob, value
    return action, logprobs, values, state["skills"][0].env_action(action)


def values_of(args, state, obs, z):
    values = torch.zeros(len(z), device=obs.device)
    for n, mask in groups(args, z):
        value = state["skills"][n].value(policy_input(args, pick(obs, mask), pick(z, mask)))
        if mask is None:
            return value
        values[mask] = value
    return values


def collect_rollout(envs, args, state, views, env_state, device):
    """num_steps steps of every env, each env acting with the skill of its current episode.
    next_obs[t] is the real s_{t+1}, also on the step an episode ends."""
    T, E = args.num_steps, args.num_envs
    obs_buf, next_buf, z_buf, actions, logprobs, values = [], [], [], [], [], []
    env_rewards = np.zeros((T, E), np.float32)
    terminated, truncated = np.zeros((T, E), bool), np.zeros((T, E), bool)
    obs, z = env_state["obs"], env_state["z"]
    acting = ActingCopy(args, state["skills"], None if env_state["draw_skills"] else int(z[0]))
    z_numpy = z.cpu().numpy()
    for t in range(T):
        action, logprob, value, env_action = acting.act(obs[:, views.policy], z_numpy)
        raw_next, reward, term, trunc, info = envs.step(env_action)
        next_obs = views.encode(raw_next)
        obs_buf.append(obs)
        next_buf.append(views.real_next(next_obs, info))
        z_buf.append(z)  # never changed in place: a new episode's skill makes a new tensor
        actions.append(action)
        logprobs.append(logprob)
        values.append(value)
        env_rewards[t], terminated[t], truncated[t] = reward, term, trunc
        env_state["episode_return"] += reward
        env_state["episode_length"] += 1
        done = term | trunc
        for k in np.flatnonzero(done):
            env_state["finished"].append((env_state["episode_return"][k], env_state["episode_length"][k]))
        env_state["episode_return"][done], env_state["episode_length"][done] = 0.0, 0
        if env_state["draw_skills"] and done.any():  # a new episode draws its skill z ~ p(z)
            z = z.clone()
            z[torch.as_tensor(done, device=z.device)] = torch.randint(args.num_skills, (int(done.sum()),),
                                                                       device=z.device)
            z_numpy = z.cpu().numpy()
        obs = next_obs
    env_state["obs"], env_state["z"] = obs, z

    def tensor(arrays):  # a list of per-step arrays, or one (T, E) array
        return torch.as_tensor(np.asarray(arrays), device=device)
    return dict(obs=tensor(obs_buf), next_obs=tensor(next_buf), z=torch.stack(z_buf), actions=tensor(actions),
                logprobs=tensor(logprobs), values=tensor(values), env_rewards=tensor(env_rewards),
                terminated=tensor(terminated), truncated=tensor(truncated))


def scale_rewards(args, state, rewards, dones, z, env_state):
    """Divide rewards by the running std of the discounted return (CleanRL's NormalizeReward),
    each network keeping its own statistics. The running return of each env restarts when its
    episode ends, so it never mixes two skills."""
    returns = torch.zeros_like(rewards)
    running = env_state["running_return"]
    for t in range(rewards.shape[0]):
        running = running * args.gamma + rewards[t]
        returns[t] = running
        running = running * (~dones[t])
    env_state["running_return"] = running
    rewards, returns, scaled = rewards.flatten(), returns.flatten(), torch.zeros(rewards.numel(), device=rewards.device)
    for n, mask in groups(args, z.flatten()):
        skill = state["skills"][n]
        skill.return_rms.update(pick(returns, mask))
        part = torch.clamp(pick(rewards, mask) / torch.sqrt(skill.return_rms.var + 1e-8), -10.0, 10.0)
        if mask is None:
            return part.view(dones.shape)
        scaled[mask] = part
    return scaled.view(dones.shape)


def compute_gae(rewards, values, next_value, dones, gamma, gae_lambda):
    """Generalised advantage estimation. dones[t]: the episode ended at step t (terminated or
    truncated); a truncation's bootstrap value is already folded into rewards[t]."""
    T = rewards.shape[0]
    advantages = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(T)):
        following = next_value if t == T - 1 else values[t + 1]
        not_done = (~dones[t]).to(rewards.dtype)
        delta = rewards[t] + gamma * following * not_done - values[t]
        last = delta + gamma * gae_lambda * not_done * last
        advantages[t] = last
    return advantages, advantages + values


def ppo_update(skill, optimizer, obs, actions, logprobs, values, advantages, returns, minibatch_size, args):
    """CleanRL's PPO update on one network: clipped surrogate, clipped value loss, normalised
    advantages, global gradient-norm clipping. Independent skill networks each get their share
    of the rollout in minibatches of the same size, so every algorithm takes as many steps."""
    batch_size = obs.shape[0]
    minibatch_size = min(minibatch_size, batch_size)
    x = skill.obs_rms.normalize(obs)  # the normaliser stays fixed during the update
    params = [p for p in skill.parameters() if p.requires_grad]  # listed once, not per minibatch
    clipfracs = []
    for _ in range(args.update_epochs):
        order = torch.randperm(batch_size)  # shuffled once per epoch; each minibatch a slice of it
        shuffled = [t[order] for t in (x, actions, logprobs, advantages, values, returns)]
        for start in range(0, batch_size - minibatch_size + 1, minibatch_size):
            mb_x, mb_actions, mb_logprobs, mb_adv, mb_values, mb_returns = (
                t[start:start + minibatch_size] for t in shuffled)
            newlogprob, entropy = skill.log_prob_entropy(mb_x, mb_actions)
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
            loss = pg_loss - args.ent_coef * entropy.mean() + args.vf_coef * v_loss
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(params, args.max_grad_norm)
            optimizer.step()
    return dict(policy_loss=pg_loss.item(), value_loss=v_loss.item(), entropy=entropy.mean().item(),
                approx_kl=approx_kl.item(), clipfrac=float(np.mean(clipfracs)))


def train_iteration(envs, views, args, state, env_state, device, writer):
    """One PPO iteration: collect, reward, advantages, PPO update of every network that acted,
    then the learned reward model on the latest samples (the inner loop of Algorithm 1)."""
    t0 = time.time()
    batch = collect_rollout(envs, args, state, views, env_state, device)
    t1 = time.time()
    T, E = batch["env_rewards"].shape
    z = batch["z"].flatten()
    obs_policy = batch["obs"][..., views.policy].flatten(0, 1)
    next_policy = batch["next_obs"][..., views.policy].flatten(0, 1)
    obs_model = batch["obs"][..., views.model].flatten(0, 1)
    next_model = batch["next_obs"][..., views.model].flatten(0, 1)
    if args.algo == "ppo":
        reward = batch["env_rewards"].flatten()
    else:
        reward = intrinsic_reward(args, state, obs_model, next_model, z)
    dones = batch["terminated"] | batch["truncated"]
    scaled = reward.view(T, E)
    if args.normalize_reward:
        scaled = scale_rewards(args, state, scaled, dones, batch["z"], env_state)
    values = batch["values"]
    # a truncation (time limit) bootstraps from the value of the real final observation
    bootstrap = (batch["truncated"] & ~batch["terminated"]).flatten()
    final_values = torch.zeros(T * E, device=device)
    with torch.no_grad():
        if bootstrap.any():
            final_values[bootstrap] = values_of(args, state, next_policy[bootstrap], z[bootstrap])
        next_obs = torch.as_tensor(env_state["obs"], device=device)[:, views.policy]
        next_value = values_of(args, state, next_obs, env_state["z"])
    advantages, returns = compute_gae(scaled + args.gamma * final_values.view(T, E), values, next_value,
                                      dones, args.gamma, args.gae_lambda)
    t2 = time.time()
    per_network = []
    actions, logprobs = batch["actions"].flatten(0, 1), batch["logprobs"].flatten()
    for n, mask in groups(args, z):
        optimizer = state["skill_optimizers"][n]
        if args.anneal_lr:
            optimizer.param_groups[0]["lr"] = (1.0 - state["global_step"] / args.total_timesteps) * args.learning_rate
        per_network.append(ppo_update(state["skills"][n], optimizer,
                                      policy_input(args, pick(obs_policy, mask), pick(z, mask)),
                                      pick(actions, mask), pick(logprobs, mask), pick(values.flatten(), mask),
                                      pick(advantages.flatten(), mask), pick(returns.flatten(), mask),
                                      T * E // args.num_minibatches, args))
    stats = {key: float(np.mean([s[key] for s in per_network])) for key in per_network[0]}
    for n, mask in groups(args, z):  # only now: the PPO ratio starts at 1 under the rollout's normaliser
        state["skills"][n].obs_rms.update(policy_input(args, pick(obs_policy, mask), pick(z, mask)))
    t3 = time.time()
    if args.algo != "ppo":
        stats["model_loss"] = fit_models(args, state, obs_model, next_model, z, first_states(dones))
    t4 = time.time()
    state["global_step"] += T * E
    record_visitation(args, state, next_model, z)
    stats.update(intrinsic_reward=reward.mean().item(), time_rollout=t1 - t0, time_reward=t2 - t1,
                 time_ppo=t3 - t2, time_model=t4 - t3)
    finished = np.array(env_state["finished"], dtype=np.float64).reshape(-1, 2)  # (return, length) per episode
    mean_return = float(finished[:, 0].mean()) if len(finished) else float("nan")
    if writer is not None:
        prefix = f"skill_{int(z[0])}" if args.schedule == "recurrent" else "skills"
        for key, value in stats.items():
            writer.add_scalar(f"{prefix}/{key}", value, state["global_step"])
        if len(finished):  # one mean per iteration, not one event per episode (64 per maze rollout)
            writer.add_scalar("charts/episodic_return", mean_return, state["global_step"])
            writer.add_scalar("charts/episodic_length", float(finished[:, 1].mean()), state["global_step"])
    stats["episodic_return"] = mean_return
    env_state["finished"] = []
    return stats


# ----------------------------------------------------------------------------- the training schedules
def new_state(args, policy_dim, model_dim, action_space, device):
    """Algorithm 1's initialisation: every skill is a copy of ONE random policy and every RND
    pair a copy of ONE random (target, predictor) pair. The baselines have one shared network
    (or N independent ones) and one discriminator / skill-dynamics model."""
    shared = args.skill_nets == "shared"
    skill = Skill(policy_dim + (args.num_skills if shared else 0), action_space, args.hidden,
                  args.actor_init_std).to(device)
    skills = [skill] if shared else [copy.deepcopy(skill) for _ in range(args.num_skills)]
    if args.algo == "rest":
        rnd = RNDPair(model_dim, args.model_hidden, args.rnd_output_dim, args.rnd_frequency, args.rnd_error)
        models = [copy.deepcopy(rnd).to(device) for _ in range(args.num_skills)]
    elif args.algo == "diayn":
        models = [Discriminator(model_dim, args.num_skills, args.model_hidden).to(device)]
    elif args.algo == "dads":
        models = [SkillDynamics(model_dim, args.num_skills, args.model_hidden).to(device)]
    else:
        models = []
    learnable = [[p for p in m.parameters() if p.requires_grad] for m in models]
    return dict(
        skills=skills, models=models,
        skill_optimizers=[torch.optim.Adam(s.parameters(), lr=args.learning_rate, eps=1e-5, fused=True)
                          for s in skills],  # fused: one kernel per step instead of one per tensor
        model_optimizers=[torch.optim.Adam(p, lr=args.model_learning_rate, fused=True) for p in learnable],
        round=0, block=0, global_step=0, initialised=False, elapsed=0.0,
        visitation=np.zeros((args.num_skills, VISITATION_BINS, VISITATION_BINS), np.int64))


VISITATION_BINS = 50  # resolution of the record of where each skill went during training (Figure 1a)


def record_visitation(args, state, positions, z):
    """Count each skill's training positions on a fine grid, so the states explored during
    training can be drawn beside those of the converged skills (Figure 1a against 1b)."""
    if env_family(args.env_id) != "maze":
        return
    cells = np.minimum((positions.cpu().numpy() * VISITATION_BINS).astype(np.int64), VISITATION_BINS - 1)
    np.add.at(state["visitation"], (z.cpu().numpy(), cells[:, 0], cells[:, 1]), 1)


def start_block(envs, views, args, block, device, skill=None):
    """Each block starts fresh episodes seeded by (seed, block), so a run resumed from a
    checkpoint at a block boundary continues exactly as the uninterrupted run. The recurrent
    schedule (and Algorithm 1's initial RND phase) gives every env the block's skill for the whole
    block; the parallel one draws z ~ p(z) per episode."""
    obs, _ = envs.reset(seed=(args.seed * 1_000_003 + block) % 2**32)  # the initial RND phase's blocks are < 0
    E = args.num_envs
    z = (torch.full((E,), skill, device=device) if skill is not None
         else torch.randint(args.num_skills, (E,), device=device))
    return dict(obs=views.encode(obs), z=z, draw_skills=skill is None, running_return=torch.zeros(E, device=device),
                finished=[], episode_return=np.zeros(E), episode_length=np.zeros(E, np.int64))


def initialise_rnds(envs, views, args, state, device):
    """Algorithm 1, first loop: each skill collects on-policy samples and fits its predictor."""
    for i in range(args.num_skills):
        env_state = start_block(envs, views, args, -1 - i, device, skill=i)
        batch = collect_rollout(envs, args, state, views, env_state, device)
        next_model = batch["next_obs"][..., views.model].flatten(0, 1)
        fit_models(args, state, batch["obs"][..., views.model].flatten(0, 1), next_model, batch["z"].flatten(),
                   first_states(batch["terminated"] | batch["truncated"]))
        state["global_step"] += args.num_envs * args.num_steps
        record_visitation(args, state, next_model, batch["z"].flatten())


def train(args, state, envs, views, device, run_dir, writer):
    """The recurrent schedule (Algorithm 1's repeat loop): skill i = 1..N, M PPO iterations each,
    round after round. The parallel schedule: every iteration all skills act and learn; blocks
    of M iterations, a round being N blocks, so both spend the same steps per round."""
    checkpoint = os.path.join(run_dir, "checkpoint.pt")
    batch = args.num_envs * args.num_steps
    start, elapsed0 = time.time(), state["elapsed"]
    if not state["initialised"]:
        if args.algo == "rest":
            initialise_rnds(envs, views, args, state, device)
        state["initialised"] = True
        save_checkpoint(checkpoint, args, state)
    result = None
    while state["global_step"] + batch <= args.total_timesteps:
        i = state["block"]
        skill = i if args.schedule == "recurrent" else None
        env_state = start_block(envs, views, args, state["round"] * args.num_skills + i, device, skill)
        for _ in range(args.epochs_per_skill):
            if state["global_step"] + batch > args.total_timesteps:
                break
            stats = train_iteration(envs, views, args, state, env_state, device, writer)
        elapsed = elapsed0 + time.time() - start
        sps = int(state["global_step"] / max(elapsed, 1e-9))
        left = (args.total_timesteps - state["global_step"]) / max(sps, 1)
        what = f"skill {i}" if args.schedule == "recurrent" else f"block {i}"
        extra = f" return {stats['episodic_return']:.1f}" if args.algo == "ppo" else ""
        print(f"round {state['round']} {what} steps {state['global_step']} SPS {sps} "
              f"reward {stats['intrinsic_reward']:.3f}{extra} left {left:.0f}s", flush=True)
        writer.add_scalar("charts/SPS", sps, state["global_step"])
        state["block"] = (i + 1) % args.num_skills
        state["round"] += state["block"] == 0
        state["elapsed"] = elapsed
        save_checkpoint(checkpoint, args, state)
        if state["block"] == 0 and state["round"] % args.eval_every_rounds == 0:
            result = log_evaluation(args, state, views, device, run_dir, writer)
    if result is None or result["env_steps"] != state["global_step"]:
        result = log_evaluation(args, state, views, device, run_dir, writer)
    return result


# ----------------------------------------------------------------------------- evaluation
@torch.no_grad()
def rollout_skills(args, state, views, device, rollouts, generator, greedy=False):
    """`rollouts` episodes of every skill; per skill a list of (T+1, obs) trajectories and returns."""
    envs = make_envs(args, rollouts)
    trajectories, returns = [], []
    for i in range(args.num_skills):
        obs, _ = envs.reset(seed=10_000_019 + args.seed * 101 + i)
        obs = views.encode(obs)
        paths, totals = [[o] for o in obs], np.zeros(rollouts)
        alive, z = np.ones(rollouts, bool), torch.full((rollouts,), i, device=device)
        while alive.any():
            _, _, _, env_action = act(args, state, torch.as_tensor(obs, device=device)[:, views.policy], z,
                                      generator, greedy)
            raw, reward, term, trunc, info = envs.step(env_action)
            obs = views.encode(raw)
            real = views.real_next(obs, info)
            for k in np.flatnonzero(alive):
                paths[k].append(real[k])
            totals += reward * alive
            alive &= ~(term | trunc)
        trajectories.append([np.array(p) for p in paths])
        returns.append(totals.tolist())
    envs.close()
    return trajectories, returns


def evaluate(args, state, views, device, run_dir):
    """The paper's metrics, `eval_repeats` times: state coverage from 1 rollout per skill and
    mutual information from `eval_rollouts` rollouts per skill, over a bins x bins grid.
    Actions are sampled with a generator seeded from --seed: evaluation is reproducible."""
    generator = torch.Generator().manual_seed(args.seed + 12345)
    family = env_family(args.env_id)
    result = dict(algo=args.algo, skill_nets=args.skill_nets, schedule=args.schedule, round=state["round"],
                  env_steps=state["global_step"])
    name = args.algo + ("-i" if args.algo in ("diayn", "dads") and args.skill_nets == "independent" else "")
    if family == "gridworld":
        trajectories, _ = rollout_skills(args, state, views, device, 1, generator, greedy=True)
        paths = [t[0].argmax(-1).tolist() for t in trajectories]
        result.update(greedy_paths=paths, state_coverage=len({s for p in paths for s in p}) / views.size)
    elif family == "maze":
        maze = mazes.MAZES[args.env_id[:-len("-v0")]]
        coverages, informations = [], []
        for _ in range(args.eval_repeats):
            trajectories, _ = rollout_skills(args, state, views, device, args.eval_rollouts, generator)
            first = [t[0][:, :2] for t in trajectories]
            every = [np.concatenate([r[:, :2] for r in t]) for t in trajectories]
            coverages.append(mazes.state_coverage(first, args.bins, cells=mazes.reachable_cells(maze, args.bins)))
            informations.append(mazes.mutual_information(every, args.bins))
        result.update(state_coverage=float(np.mean(coverages)), state_coverage_std=float(np.std(coverages)),
                      mutual_information=float(np.mean(informations)),
                      mutual_information_std=float(np.std(informations)),
                      state_coverage_repeats=coverages, mutual_information_repeats=informations)
        np.save(os.path.join(run_dir, "training_visitation.npy"), state["visitation"])
        mazes.plot_skills(maze, [[r[:, :2] for r in t] for t in trajectories],
                          path=os.path.join(run_dir, "skills.png"),
                          title=f"{name} on {args.env_id}: SC {result['state_coverage']:.2f}, "
                                f"MI {result['mutual_information']:.2f}")
    else:
        trajectories, returns = rollout_skills(args, state, views, device, 3, generator)
        x = [[r[:, 0] for r in t] for t in trajectories]  # the model view keeps x at index 0
        result.update(max_abs_x=[float(max(np.abs(r).max() for r in xs)) for xs in x],
                      final_x=[float(np.mean([r[-1] for r in xs])) for xs in x],
                      episodic_return=[float(np.mean(r)) for r in returns])
        plot_x_positions(x, os.path.join(run_dir, "x_position.png"), f"{name} on {args.env_id}")
        if args.capture_video:
            record_videos(args, state, views, device, os.path.join(run_dir, "videos"))
    with open(os.path.join(run_dir, "eval.json"), "w") as f:
        json.dump(result, f, indent=2)
    return result


def plot_x_positions(x_per_skill, path, title):
    """Figure 6: x position against time step, one colour per skill, 3 rollouts each. Drawn on a
    bare matplotlib Figure, so it never changes the backend of a notebook that calls it."""
    from matplotlib.figure import Figure
    ax = Figure(figsize=(6, 4)).subplots()
    for i, rollouts in enumerate(x_per_skill):
        for r in rollouts:
            ax.plot(r, color=f"C{i % 10}", lw=1)
    ax.set(xlabel="time step", ylabel="x position", title=title)
    ax.figure.savefig(path, dpi=100, bbox_inches="tight")


@torch.no_grad()
def record_videos(args, state, views, device, folder):
    """One episode of every skill, rendered off-screen, as videos/skill_<i>.mp4 (its own seeded
    generator: the evaluation's numbers do not depend on whether videos are made)."""
    import imageio
    generator = torch.Generator().manual_seed(args.seed + 54321)
    env = gym.make(args.env_id, render_mode="rgb_array", exclude_current_positions_from_observation=False)
    os.makedirs(folder, exist_ok=True)
    for i in range(args.num_skills):
        obs, _ = env.reset(seed=20_000_003 + args.seed * 101 + i)
        try:
            frames = [env.render()]
        except Exception as error:  # no GL backend: say which setting to change, not GL's traceback
            fail(f"--capture-video could not render {args.env_id} with MUJOCO_GL="
                 f"{os.environ.get('MUJOCO_GL', '')!r} ({type(error).__name__}: {error}); "
                 "use MUJOCO_GL=egl (libegl1) or MUJOCO_GL=osmesa (libosmesa6)")
        done, z = False, torch.full((1,), i, device=device)
        while not done:
            obs_t = torch.as_tensor(views.encode(obs[None]), device=device)
            _, _, _, env_action = act(args, state, obs_t[:, views.policy], z, generator)
            obs, _, terminated, truncated, _ = env.step(env_action[0])
            frames.append(env.render())
            done = terminated or truncated
        imageio.mimwrite(os.path.join(folder, f"skill_{i}.mp4"), frames, fps=env.metadata["render_fps"],
                         macro_block_size=1)
    env.close()


def log_evaluation(args, state, views, device, run_dir, writer):
    result = evaluate(args, state, views, device, run_dir)
    for key in ("state_coverage", "mutual_information"):
        if key in result:
            writer.add_scalar(f"eval/{key}", result[key], state["global_step"])
    print("eval", json.dumps({k: v for k, v in result.items() if not isinstance(v, list)}), flush=True)
    return result


# ----------------------------------------------------------------------------- checkpoints
def save_checkpoint(path, args, state):
    """All networks, normalisers, optimisers and random states, written atomically."""
    payload = dict(
        args=dataclasses.asdict(args),
        modules=[m.state_dict() for m in state["skills"] + state["models"]],
        optimizers=[o.state_dict() for o in state["skill_optimizers"] + state["model_optimizers"]],
        progress={k: state[k] for k in ("round", "block", "global_step", "initialised", "elapsed", "visitation")},
        rng=dict(torch=torch.get_rng_state(), numpy=np.random.get_state(), python=random.getstate()))
    torch.save(payload, path + ".tmp")
    os.replace(path + ".tmp", path)


def load_checkpoint(run_dir):
    path = os.path.join(run_dir, "checkpoint.pt")
    if not os.path.isfile(path):
        fail(f"no checkpoint at {path!r}")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=False)
        args = Args(**payload["args"])
    except Exception as error:  # a file that is not ours, or from an incompatible version
        fail(f"{path!r} is not a rest.py checkpoint this version can read ({type(error).__name__})")
    return args, payload


def restore_state(state, payload):
    for module, saved in zip(state["skills"] + state["models"], payload["modules"]):
        module.load_state_dict(saved)
    for optimizer, saved in zip(state["skill_optimizers"] + state["model_optimizers"], payload["optimizers"]):
        optimizer.load_state_dict(saved)
    state.update(payload["progress"])
    torch.set_rng_state(payload["rng"]["torch"])
    np.random.set_state(payload["rng"]["numpy"])
    random.setstate(payload["rng"]["python"])


# ----------------------------------------------------------------------------- main
def main(args):
    payload, run_dir = None, None
    if args.eval or args.resume:
        run_dir = args.eval or args.resume
        saved, payload = load_checkpoint(run_dir)
        if args.resume and not payload["optimizers"]:
            fail(f"{run_dir!r} holds an evaluation-only checkpoint (no optimiser state): --eval it, or train anew")
        for key in ("eval", "resume", "cuda", "capture_video"):  # this command's, not the saved run's
            setattr(saved, key, getattr(args, key))
        args = saved
    args = resolve_args(args)
    run_dir = run_dir or os.path.join("runs", args.run_name)
    os.makedirs(run_dir, exist_ok=True)
    device = torch.device("cuda" if args.cuda and torch.cuda.is_available() else "cpu")
    if args.cuda and device.type != "cuda":
        print("warning: --cuda given but CUDA is not available; running on the CPU", file=sys.stderr)
    torch.set_num_threads(args.threads)
    random.seed(args.seed)
    np.random.seed(args.seed)
    torch.manual_seed(args.seed)

    envs = make_envs(args, args.num_envs)
    views = Views(env_family(args.env_id), envs.single_observation_space)
    probe = views.encode(envs.single_observation_space.sample()[None])
    state = new_state(args, probe[:, views.policy].shape[1], probe[:, views.model].shape[1],
                      envs.single_action_space, device)
    if payload is not None:
        restore_state(state, payload)
    if args.eval:
        result = evaluate(args, state, views, device, run_dir)
        print(json.dumps(result))
        return result
    from torch.utils.tensorboard import SummaryWriter
    writer = SummaryWriter(run_dir)
    if payload is None:
        writer.add_text("hyperparameters", "|param|value|\n|-|-|\n" + "\n".join(
            f"|{k}|{v}|" for k, v in dataclasses.asdict(args).items()))
    result = train(args, state, envs, views, device, run_dir, writer)
    writer.close()
    envs.close()
    return result


if __name__ == "__main__":
    main(tyro.cli(Args))
