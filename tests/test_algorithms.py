"""The table of algorithms is the one place to extend rest.py: a new algorithm, defined outside rest.py as one
RewardModel subclass and one row of ALGORITHMS, trains, evaluates, checkpoints and resumes with rest.py's own main
(docs/adding_an_algorithm.md shows the same example)."""

import ast
import copy
import json
import os

import pytest
import torch
import torch.nn as nn
import torch.nn.functional as F

import rest


class Distance(nn.Module):
    """LSD's state representation phi(s), 1-Lipschitz through spectral normalisation of each layer."""

    def __init__(self, obs_dim, num_skills, hidden):
        super().__init__()
        sn = nn.utils.parametrizations.spectral_norm
        self.phi = nn.Sequential(sn(nn.Linear(obs_dim, hidden)), nn.ReLU(), sn(nn.Linear(hidden, hidden)),
                                 nn.ReLU(), sn(nn.Linear(hidden, num_skills)))
        self.num_skills = num_skills

    def travel(self, obs, next_obs, z):
        """(phi(s') - phi(s)) . z, z one-hot: how far the step went along the skill's direction."""
        return ((self.phi(next_obs) - self.phi(obs)) * F.one_hot(z, self.num_skills)).sum(-1)

    def update_statistics(self, obs, next_obs):
        pass  # phi sees raw positions: nothing to normalise

    def loss(self, obs, next_obs, z):
        return -self.travel(obs, next_obs, z).mean()


class LSDReward(rest.RewardModel):
    """An LSD-style reward: each skill is paid its distance travelled along its own direction in phi-space."""

    def __init__(self, args, obs_dim, device):
        super().__init__(args, [Distance(obs_dim, args.num_skills, args.model_hidden).to(device)])

    def reward(self, obs, next_obs, z, env_reward):
        return self.networks[0].travel(obs, next_obs, z)


@pytest.fixture
def lsd(monkeypatch):
    monkeypatch.setitem(rest.ALGORITHMS, "lsd", rest.Algorithm(LSDReward, shared=True, schedule="parallel",
                                                               initial_phase=False, label="LSD"))


def tiny(tmp_path, **fields):
    return rest.Args(**{**dict(env_id="DoorMaze-v0", algo="lsd", num_skills=3, epochs_per_skill=2, num_envs=8,
                               num_steps=25, num_minibatches=2, update_epochs=2, model_steps=5,
                               total_timesteps=8 * 25 * 12, eval_rollouts=3, eval_repeats=2, eval_every_rounds=1,
                               runs_dir=str(tmp_path), run_name="lsd"), **fields})


def test_an_algorithm_added_from_outside_trains_evaluates_and_resumes_bit_for_bit(tmp_path, monkeypatch, lsd):
    """One class and one row: rest.py's main trains it, writes eval.json and its checkpoint, and a run killed in
    the middle goes on with --resume to exactly the uninterrupted run's numbers; --eval repeats them."""
    whole = rest.main(tiny(tmp_path / "whole"))
    assert whole["algo"] == "lsd" and 0 < whole["state_coverage"] <= 1
    original, calls = rest.train_iteration, []

    def die_at_the_seventh(*args, **kwargs):
        calls.append(1)
        if len(calls) == 7:
            raise KeyboardInterrupt
        return original(*args, **kwargs)

    monkeypatch.setattr(rest, "train_iteration", die_at_the_seventh)
    with pytest.raises(KeyboardInterrupt):
        rest.main(tiny(tmp_path / "killed"))
    monkeypatch.setattr(rest, "train_iteration", original)
    folder = str(tmp_path / "killed" / "lsd")
    resumed = rest.main(rest.Args(resume=folder))
    assert resumed == whole
    with open(os.path.join(folder, "eval.json")) as f:
        assert json.load(f) == whole
    assert rest.main(rest.Args(eval=folder)) == whole
    _, training, _ = rest.load_run(folder)
    assert isinstance(training.reward_model, LSDReward)


def test_the_added_reward_is_what_pays_the_skills(tmp_path, monkeypatch, lsd):
    """train_iteration asks the row's reward model, never a name: the rollout's reward is LSD's travel."""
    seen = []
    original = LSDReward.reward

    def spy(self, obs, next_obs, z, env_reward):
        expected = copy.deepcopy(self.networks[0]).travel(obs, next_obs, z)  # before its power iteration moves on
        reward = original(self, obs, next_obs, z, env_reward)
        seen.append(torch.equal(reward, expected))
        return reward

    monkeypatch.setattr(LSDReward, "reward", spy)
    rest.main(tiny(tmp_path, total_timesteps=8 * 25 * 4))
    assert seen and all(seen)


def test_no_function_of_rest_py_asks_for_an_algorithm_by_name():
    """The training, evaluation and checkpoint code read the row: `args.algo` appears only where the row is looked
    up and where its name is recorded or printed."""
    tree = ast.parse(open(rest.__file__).read())
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}
    names = set(rest.ALGORITHMS) | {row.label for row in rest.ALGORITHMS.values()}

    def allowed(use):  # the row's lookup, the check of the name against the table, or the name recorded or printed
        parent = parents[use]
        return (isinstance(parent, ast.Subscript) and ast.unparse(parent.value) == "ALGORITHMS"
                or isinstance(parent, ast.Compare) and ast.unparse(parent.comparators[-1]) == "ALGORITHMS"
                or isinstance(parent, (ast.FormattedValue, ast.keyword)))
    uses = [node for node in ast.walk(tree) if isinstance(node, ast.Attribute) and node.attr == "algo"]
    assert uses and [ast.unparse(parents[use]) for use in uses if not allowed(use)] == []
    functions = [node for node in ast.walk(tree) if isinstance(node, (ast.FunctionDef, ast.Lambda))]
    named = [ast.unparse(node) for function in functions for node in ast.walk(function)  # a name or label as a key
             if isinstance(node, (ast.Compare, ast.Subscript, ast.Call)) and any(
                 isinstance(c, ast.Constant) and c.value in names for c in ast.iter_child_nodes(node))]
    assert named == []
