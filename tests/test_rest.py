"""Tests of rest.py: Eq. 7, GAE, Algorithm 1's schedule, checkpoints, determinism, the CLI."""

import ast
import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
import torch.nn as nn
from hypothesis import given, settings
from hypothesis import strategies as st

import rest
import runs
from cli import refused_cli, refused_in_process

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

errors_strategy = st.integers(2, 8).flatmap(lambda n: st.lists(
    st.lists(st.floats(0, 50, allow_nan=False), min_size=3, max_size=3), min_size=n, max_size=n))


# ----------------------------------------------------------------------------- Eq. 6 and 7
@settings(max_examples=200, deadline=None)
@given(errors_strategy, st.floats(0.01, 20), st.data())
def test_eq7_lies_between_scaled_min_and_scaled_min_plus_log(errors, alpha, data):
    """Eq. 7 is a soft minimum: alpha*min_j e_j <= r_i <= alpha*min_j e_j + log(N-1), and r_i <= alpha*mean_j e_j."""
    errors = torch.tensor(errors, dtype=torch.float64)
    i = data.draw(st.integers(0, errors.shape[0] - 1))
    reward = rest.rest_reward(errors, i, alpha)
    others = torch.cat([errors[:i], errors[i + 1:]])
    scaled_min = alpha * others.min(0).values
    assert torch.all(reward >= scaled_min - 1e-9)
    assert torch.all(reward <= scaled_min + math.log(others.shape[0]) + 1e-9)
    assert torch.all(reward <= alpha * others.mean(0) + 1e-9)


@settings(max_examples=100, deadline=None)
@given(errors_strategy, st.floats(0.01, 20), st.data())
def test_skill_reward_never_depends_on_its_own_rnd(errors, alpha, data):
    """Eq. 6/7 range over j != i only: changing skill i's RND errors leaves r_i unchanged."""
    errors = torch.tensor(errors, dtype=torch.float64)
    i = data.draw(st.integers(0, errors.shape[0] - 1))
    changed = errors.clone()
    changed[i] = torch.tensor(data.draw(st.lists(st.floats(0, 1e6), min_size=3, max_size=3)), dtype=torch.float64)
    for hard_min in (False, True):
        assert torch.equal(rest.rest_reward(errors, i, alpha, hard_min), rest.rest_reward(changed, i, alpha, hard_min))


def test_eq7_stays_finite_for_huge_errors():
    """The log-sum-exp form keeps Eq. 7 finite where exp(-alpha e) underflows to 0 for every j."""
    errors = torch.tensor([[1e6, 1e20], [2e6, 1e21], [3e6, 5e20]], dtype=torch.float32)
    reward = rest.rest_reward(errors, 0, alpha=10.0)
    assert torch.all(torch.isfinite(reward))
    assert reward[0].item() == pytest.approx(10.0 * 2e6, rel=1e-5)


def test_eq7_tends_to_eq6_as_alpha_grows():
    """Eq. 7 is the soft version of Eq. 6: r_i / alpha -> min_{j != i} e_j as alpha -> infinity."""
    errors = torch.rand(5, 100, dtype=torch.float64) + 0.01
    hard = rest.rest_reward(errors, 2, 1.0, hard_min=True)
    gaps = [(rest.rest_reward(errors, 2, alpha) / alpha - hard).abs().max().item() for alpha in (1, 10, 100, 1e4)]
    assert gaps == sorted(gaps, reverse=True)
    assert gaps[-1] < 1e-3


def test_eq7_equals_direct_formula_on_small_values():
    """Eq. 7 as printed: -log[(1/(N-1)) sum_{j != i} exp(-alpha e_j)]."""
    errors = torch.tensor([[0.3], [0.1], [0.7]], dtype=torch.float64)
    direct = -math.log((math.exp(-2 * 0.3) + math.exp(-2 * 0.7)) / 2)
    assert rest.rest_reward(errors, 1, 2.0).item() == pytest.approx(direct, rel=1e-12)


# ----------------------------------------------------------------------------- GAE
def naive_gae(rewards, values, next_value, dones, gamma, lam):
    """Advantage as the explicit sum of (gamma*lambda)^k delta_{t+k}, cut at the end of an episode."""
    T, E = rewards.shape
    all_values = np.concatenate([values, next_value[None]])
    advantages = np.zeros((T, E))
    for e in range(E):
        for t in range(T):
            total, weight = 0.0, 1.0
            for k in range(t, T):
                bootstrap = 0.0 if dones[k, e] else gamma * all_values[k + 1, e]
                total += weight * (rewards[k, e] + bootstrap - values[k, e])
                if dones[k, e]:
                    break
                weight *= gamma * lam
            advantages[t, e] = total
    return advantages


@settings(max_examples=50, deadline=None)
@given(st.integers(1, 12), st.integers(1, 4), st.floats(0.5, 1.0), st.floats(0.0, 1.0), st.integers(0, 2**31 - 1))
def test_gae_matches_naive_loop_with_episode_ends(T, E, gamma, lam, seed):
    """GAE (used by the paper with PPO): the recursion equals the explicit truncated sum."""
    rng = np.random.default_rng(seed)
    rewards, values = rng.normal(size=(T, E)), rng.normal(size=(T, E))
    next_value, dones = rng.normal(size=E), rng.random((T, E)) < 0.3
    adv, ret = rest.compute_gae(torch.tensor(rewards), torch.tensor(values), torch.tensor(next_value),
                                torch.tensor(dones), gamma, lam)
    expected = naive_gae(rewards, values, next_value, dones, gamma, lam)
    np.testing.assert_allclose(adv.numpy(), expected, atol=1e-9)
    np.testing.assert_allclose(ret.numpy(), expected + values, atol=1e-9)


# ----------------------------------------------------------------------------- Algorithm 1
def small_args(tmp_path, **overrides):
    fields = dict(env_id="DoorMaze-v0", num_skills=3, epochs_per_skill=2, num_envs=8, num_steps=25,
                  num_minibatches=2, update_epochs=2, model_steps=5, total_timesteps=8 * 25 * 13,
                  eval_rollouts=3, eval_repeats=2, eval_every_rounds=1, runs_dir=str(tmp_path), run_name="run")
    fields.update(overrides)
    return rest.Args(**fields)


def run_dir(args):
    return os.path.join(args.runs_dir, args.run_name)


def snapshot(modules):
    return [{k: v.clone() for k, v in m.state_dict().items()} for m in modules]


def changed(before, after):
    return [any(not torch.equal(b[k], a[k]) for k in b) for b, a in zip(before, after)]


def test_schedule_follows_algorithm_1(tmp_path, monkeypatch):
    """Algorithm 1: every RND is fitted once before any policy update, then skills 1..N in order, M epochs each, round after round."""
    calls, captured = [], {}
    original_new_state, original_fit, original_ppo = rest.new_training_state, rest.fit_network, rest.ppo_update

    def capture_state(*a, **k):
        captured["training"] = original_new_state(*a, **k)
        return captured["training"]

    def record_fit(rnd, *a, **k):
        calls.append(("rnd", [id(r) for r in captured["training"].reward_model.networks].index(id(rnd))))
        return original_fit(rnd, *a, **k)

    def record_ppo(args, skill, *a, **k):
        calls.append(("ppo", [id(s) for s in captured["training"].skills].index(id(skill))))
        return original_ppo(args, skill, *a, **k)

    monkeypatch.setattr(rest, "new_training_state", capture_state)
    monkeypatch.setattr(rest, "fit_network", record_fit)
    monkeypatch.setattr(rest, "ppo_update", record_ppo)
    args = small_args(tmp_path)
    rest.main(args)
    N, M = args.num_skills, args.epochs_per_skill
    assert calls[:N] == [("rnd", i) for i in range(N)]
    epochs = (args.total_timesteps - N * 8 * 25) // (8 * 25)
    expected = []
    for k in range(epochs):
        skill = (k // M) % N
        expected += [("ppo", skill), ("rnd", skill)]
    assert calls[N:] == expected


def test_only_the_active_skill_changes_during_its_epochs(tmp_path, monkeypatch):
    """Algorithm 1: during skill i's M epochs only pi_i and f^_i (and their statistics) change."""
    original = rest.train_iteration
    seen = []

    def checked(args, training, envs, views, episodes, *a, **k):
        i = int(episodes.z[0])
        assert bool((episodes.z == i).all())
        before = snapshot(training.skills + training.reward_model.networks)
        stats = original(args, training, envs, views, episodes, *a, **k)
        moved = changed(before, snapshot(training.skills + training.reward_model.networks))
        N = args.num_skills
        assert moved[i] and moved[N + i]
        assert not any(m for j, m in enumerate(moved) if j not in (i, N + i))
        seen.append(i)
        return stats

    monkeypatch.setattr(rest, "train_iteration", checked)
    rest.main(small_args(tmp_path))
    assert sorted(set(seen)) == [0, 1, 2]


def test_every_skill_starts_as_a_copy_of_one_policy_and_one_rnd_pair(tmp_path):
    """Algorithm 1's initialisation: pi_i = pi and (f^_i, f_i) = (f^, f) for every i."""
    args = rest.resolve_args(small_args(tmp_path))
    envs = rest.make_envs(args, 2)
    views = rest.Views("DoorMaze-v0", envs.single_observation_space)
    training = rest.new_training_state(args, views, envs.single_action_space, "cpu")
    for group in (training.skills, training.reward_model.networks):
        first = group[0].state_dict()
        for module in group[1:]:
            assert all(torch.equal(first[k], v) for k, v in module.state_dict().items())
            assert all(p is not q for p, q in zip(module.parameters(), group[0].parameters()))


# ----------------------------------------------------------------------------- checkpoints and seeds
def read_eval(args):
    with open(os.path.join(run_dir(args), "eval.json")) as f:
        return json.load(f)


def test_same_seed_gives_the_same_eval_json(tmp_path):
    """Seeds reproduce: two runs with one seed on the CPU write identical eval.json."""
    first = small_args(tmp_path, run_name="a")
    second = small_args(tmp_path, run_name="b")
    rest.main(first)
    rest.main(second)
    assert read_eval(first) == read_eval(second)
    other = small_args(tmp_path, run_name="c", seed=2)
    rest.main(other)
    assert read_eval(other) != read_eval(first)


def killed_after_four_checkpoints(args, monkeypatch):
    """rest.main(args) stopped by a KeyboardInterrupt just after its fourth checkpoint is written, as a killed run."""
    original_save, saves = rest.save_checkpoint, []

    def save_then_die(*a, **k):
        original_save(*a, **k)
        saves.append(1)
        if len(saves) == 4:
            raise KeyboardInterrupt

    monkeypatch.setattr(rest, "save_checkpoint", save_then_die)
    with pytest.raises(KeyboardInterrupt):
        rest.main(args)
    monkeypatch.setattr(rest, "save_checkpoint", original_save)
    assert len(saves) == 4


def test_killed_run_resumes_to_the_same_metrics(tmp_path, monkeypatch):
    """A killed run loses at most the work since its last checkpoint: --resume ends where the uninterrupted run ends."""
    whole = small_args(tmp_path, run_name="whole")
    expected = rest.main(whole)

    killed = small_args(tmp_path, run_name="killed")
    killed_after_four_checkpoints(killed, monkeypatch)
    resumed = rest.main(rest.Args(resume=run_dir(killed)))
    assert resumed == expected
    assert read_history(killed) == read_history(whole)



DRAWS = {"rand", "randn", "randint", "randperm", "multinomial", "normal", "bernoulli", "poisson"}


def device_draws(source, name):
    """The calls in `source` of a torch random draw that names a device, or that follows another tensor's device
    (rand_like and its kind), as name:line."""
    return [f"{name}:{node.lineno}" for node in ast.walk(ast.parse(source)) if isinstance(node, ast.Call)
            and isinstance(node.func, ast.Attribute) and (node.func.attr.endswith("_like") and node.func.attr[:-5]
                                                          in DRAWS or node.func.attr in DRAWS
                                                          and any(k.arg == "device" for k in node.keywords))]


def test_every_random_draw_of_training_is_made_by_the_cpu_generator():
    """--resume restores the CPU generator's state (runs.write_checkpoint), not a GPU's: so every random draw of the
    training code (skills z ~ p(z), action noise, minibatch order) is made on the CPU and then moved, and a resumed
    --cuda run draws what the uninterrupted one drew. Read off the syntax trees: no draw names a device."""
    assert device_draws("a = torch.randint(3, (2,), device=d); b = torch.randn_like(a); c = torch.randperm(4)",
                        "example") == ["example:1", "example:1"]
    found = []
    for name in runs.TRAINING_CODE:
        with open(os.path.join(ROOT, name)) as f:
            found += device_draws(f.read(), name)
    assert not found


def read_history(args):
    with open(os.path.join(run_dir(args), "eval_history.jsonl")) as f:
        return [json.loads(line) for line in f]


def test_eval_history_keeps_every_evaluation_in_order_the_last_is_eval_json(tmp_path):
    """coverage against env steps; one line per evaluation of training, the last one eval.json's."""
    args = small_args(tmp_path)
    result = rest.main(args)
    history = read_history(args)
    steps = [line["env_steps"] for line in history]
    assert len(history) == 2 and steps == sorted(set(steps))  # after round 0, and where the budget ends in round 1
    assert history[-1] == result == read_eval(args)
    assert all(0 < line["state_coverage"] <= 1 for line in history)


def test_run_killed_while_evaluating_evaluates_again_on_resume(tmp_path, monkeypatch):
    """A kill during an evaluation loses only the work since the last checkpoint: the resumed run's history of
    evaluations is the uninterrupted run's, each evaluation once."""
    whole = small_args(tmp_path, run_name="whole")
    rest.main(whole)
    killed = small_args(tmp_path, run_name="killed")
    original = rest.evaluate

    def evaluate_then_die(*a, **k):
        original(*a, **k)  # eval.json and the history line are written, the checkpoint after them is not
        raise KeyboardInterrupt

    monkeypatch.setattr(rest, "evaluate", evaluate_then_die)
    with pytest.raises(KeyboardInterrupt):
        rest.main(killed)
    assert len(read_history(killed)) == 1
    monkeypatch.setattr(rest, "evaluate", original)
    rest.main(rest.Args(resume=run_dir(killed)))
    assert read_history(killed) == read_history(whole)


def test_eval_of_a_checkpoint_reproduces_eval_json(tmp_path):
    """A checkpoint reloads and evaluates to the same numbers as at the end of training."""
    args = small_args(tmp_path)
    trained = rest.main(args)
    again = rest.main(rest.Args(eval=run_dir(args)))
    assert again == trained == read_eval(args)


# ----------------------------------------------------------------------------- CLI
def run_cli(*argv, cwd=ROOT):
    return subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), *argv], capture_output=True,
                          text=True, cwd=cwd, timeout=120)


@pytest.mark.parametrize("argv, words", [
    (["--env-id", "NoSuchMaze-v0"], ["NoSuchMaze-v0", "DoorMaze-v0", "9RoomMaze-v0"]),
    (["--num-skills", "1"], ["--num-skills", "1"]),
    (["--alpha", "0"], ["--alpha", "0"]),
    (["--alpha", "-3"], ["--alpha", "-3"]),
    (["--total-timesteps", "0"], ["--total-timesteps", "0"]),
    (["--num-steps", "-5"], ["--num-steps", "-5"]),
    (["--num-envs", "0"], ["--num-envs", "0"]),
    (["--learning-rate", "0"], ["--learning-rate", "0"]),
    (["--env-id", "Hopper-v4", "--total-timesteps", "100"], ["--total-timesteps", "100"]),
    (["--seed", "-1"], ["--seed", "-1"]),
    (["--num-minibatches", "5000"], ["--num-minibatches", "5000", "3200"]),
    (["--resume", "/no/such/run"], ["/no/such/run"]),
    (["--eval", "/no/such/run"], ["/no/such/run"]),
])
def test_bad_input_gets_one_clear_line_and_exit_2(argv, words, capsys, monkeypatch):
    """Bad input: one line naming the bad value, exit status 2, never a traceback (rest.py's command line in this
    process, tests/cli.py; the tests below and tests/test_run_folders.py start the command itself)."""
    line = refused_in_process(capsys, monkeypatch, *argv)
    for word in words:
        assert word in line


def test_bad_input_to_the_command_itself_gets_one_clear_line_and_exit_2():
    line = refused_cli(run_cli("--alpha", "-3"))
    assert "--alpha" in line and "-3" in line


def test_unknown_choice_is_refused_by_the_parser_naming_it():
    """tyro refuses a value outside a flag's choices: exit status 2, the value and the choices named, no traceback."""
    result = run_cli("--algo", "sac")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "sac" in result.stderr and "diayn" in result.stderr


def test_eval_of_a_file_that_is_not_a_checkpoint_is_refused(tmp_path):
    """--eval of an incompatible checkpoint: one clear line, exit status 2."""
    (tmp_path / "checkpoint.pt").write_bytes(b"not a checkpoint")
    result = run_cli("--eval", str(tmp_path))
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "not a rest.py checkpoint" in result.stderr


def test_help_documents_the_paper_flags():
    """--help is the documentation: N, M, alpha, Eq. 6 and the budget are all there."""
    result = run_cli("--help")
    assert result.returncode == 0
    for flag in ("--num-skills", "--epochs-per-skill", "--alpha", "--hard-min", "--total-timesteps",
                 "--seed", "--run-name", "--resume", "--eval", "--rnd-error"):
        assert flag in result.stdout
    assert "(default: None)" not in result.stdout  # every unset flag says what it becomes
    help_text = " ".join(result.stdout.replace("│", " ").split())
    for name, value in rest.PRESETS["maze"].items():  # each per-family default, from PRESETS
        families = ", ".join(f"{family} {preset[name]}" for family, preset in rest.PRESETS.items())
        assert f"{runs.flag(name)} " in help_text and f"(default: {families})" in help_text, name



def test_the_docs_defaults_table_is_rest_py_s_presets():
    """docs/implementation_details.md's per-family defaults table gives every family's PRESETS values, row for row."""
    with open(os.path.join(ROOT, "docs", "implementation_details.md")) as f:
        text = f.read()
    lines = text[text.index("| family | N | M |"):].splitlines()
    rows = {line.split(" | ")[0].strip("| "): line.strip("|").split(" | ")[1:] for line in lines[2:5]}
    for family, label in (("maze", "mazes"), ("mujoco", "MuJoCo"), ("gridworld", "grid world")):
        preset, row = dict(rest.PRESETS[family], num_skills=rest.Args.num_skills), rows[label]
        shown = lambda text: text.replace(" (authors)", "").strip()
        assert [shown(cell) for cell in row] == [
            str(preset["num_skills"]), str(preset["epochs_per_skill"]), f"{preset['alpha']:g}",
            f"{preset['total_timesteps']:,}", f"{preset['num_envs']} x {preset['num_steps']}",
            f"{preset['update_epochs']} x {preset['num_minibatches']}", str(preset["hidden"]),
            f"{preset['rnd_frequency']:g}, {preset['model_steps']}, "
            + f"{preset['model_learning_rate']:.0e}".replace("e-0", "e-")], family


# ----------------------------------------------------------------------------- baselines
def test_perfect_discriminator_pays_log_n_on_exclusive_states_and_zero_on_shared_ones():
    """Section 3.1: with q(z|s) = p(z|s), a state only skill k visits pays log N, one shared equally pays 0."""
    N = 4
    q = torch.tensor([[1.0, 0.0, 0.0, 0.0], [0.25, 0.25, 0.25, 0.25]])
    reward = rest.diayn_reward(torch.log(q), torch.tensor([0, 2]))
    assert reward[0].item() == pytest.approx(math.log(N))
    assert reward[1].item() == pytest.approx(0.0, abs=1e-7)


@settings(max_examples=50, deadline=None)
@given(st.integers(2, 3), st.integers(2, 3), st.integers(1, 3), st.integers(2, 4), st.integers(0, 2**31 - 1))
def test_diayn_reward_agrees_with_gridworld_perfect_discriminator(rows, cols, horizon, N, seed):
    """Eq. 3 in rest.py equals gridworld.py's perfect-discriminator reward on random grid worlds."""
    import gridworld
    world = gridworld.GridWorld(rows=rows, cols=cols, horizon=horizon)
    rng = np.random.default_rng(seed)
    legal = world.legal_paths
    paths = [tuple(legal[k]) for k in rng.integers(len(legal), size=N)]
    counts = gridworld.visitation_counts(world, paths).astype(float)   # [N, n_states]
    total = counts.sum(0)
    q = np.where(total > 0, counts / np.maximum(total, 1), 1.0 / N).T   # [n_states, N]
    with np.errstate(divide="ignore"):
        log_q = torch.tensor(np.log(q))
    expected = gridworld.parallel_reward(world, paths)
    for z in range(N):
        got = rest.diayn_reward(log_q, torch.full((world.n_states,), z)).numpy()
        np.testing.assert_allclose(got, expected[z], atol=1e-12)


@settings(max_examples=100, deadline=None)
@given(st.integers(2, 10), st.integers(1, 20), st.integers(0, 2**31 - 1))
def test_dads_reward_is_log_n_for_a_unique_explanation_zero_for_none_and_never_above_log_n(N, B, seed):
    """Eq. 4 (DADS form): log q(s'|s,z) - log (1/N) sum_j q(s'|s,z_j) <= log N, = 0 when all z explain s' equally."""
    generator = torch.Generator().manual_seed(seed)
    log_q = torch.randn(B, N, generator=generator, dtype=torch.float64) * 5
    z = torch.randint(N, (B,), generator=generator)
    assert torch.all(rest.dads_reward(log_q, z) <= math.log(N) + 1e-12)
    assert torch.allclose(rest.dads_reward(torch.zeros(B, N, dtype=torch.float64), z),
                          torch.zeros(B, dtype=torch.float64))
    unique = torch.full((B, N), -1e4, dtype=torch.float64)
    unique[torch.arange(B), z] = 0.0
    assert torch.allclose(rest.dads_reward(unique, z), torch.full((B,), math.log(N), dtype=torch.float64))


def test_skill_dynamics_scores_every_skill_for_every_sample():
    """DADS needs q(s'|s,z_j) for all N skills: log_q is [B, N] and row b, column z uses skill z's one-hot."""
    model = rest.SkillDynamics(2, 3, 16)
    obs, next_obs = torch.rand(5, 2), torch.rand(5, 2)
    log_q = model.log_q(obs, next_obs)
    assert log_q.shape == (5, 3)
    for j in range(3):
        x = torch.cat([model.obs_rms.normalize(obs), torch.nn.functional.one_hot(torch.full((5,), j), 3).float()], -1)
        mean = model.net(x)
        delta = model.delta_rms.normalize(next_obs - obs)
        expected = torch.distributions.Normal(mean, 1.0).log_prob(delta).sum(-1)
        assert torch.allclose(log_q[:, j], expected, atol=1e-6)


def test_parallel_schedule_updates_every_skill_each_iteration(tmp_path, monkeypatch):
    """The baselines' parallel paradigm: every iteration all N skill networks and the discriminator learn."""
    original = rest.train_iteration
    iterations = []

    def checked(args, training, *a, **k):
        before = snapshot(training.skills + training.reward_model.networks)
        stats = original(args, training, *a, **k)
        iterations.append(changed(before, snapshot(training.skills + training.reward_model.networks)))
        return stats

    monkeypatch.setattr(rest, "train_iteration", checked)
    rest.main(small_args(tmp_path, algo="diayn-i", num_envs=32, total_timesteps=32 * 25 * 6))
    assert len(iterations) == 6
    assert all(len(moved) == 4 and all(moved) for moved in iterations)


@pytest.mark.parametrize("algo", ["rest", "rest-parallel", "diayn", "diayn-i", "dads", "dads-i"])
def test_every_algorithm_trains_and_evaluates_on_a_maze(tmp_path, algo):
    """Smoke run of ReST, its parallel ablation, DIAYN(-i) and DADS(-i): eval.json holds SC in [0,1] and MI in [0, log N]."""
    args = small_args(tmp_path, algo=algo)
    result = rest.main(args)
    assert result == read_eval(args)
    assert result["algo"] == algo
    assert 0.0 < result["state_coverage"] <= 1.0
    assert 0.0 <= result["mutual_information"] <= math.log(args.num_skills) + 1e-9
    assert os.path.isfile(os.path.join(run_dir(args), "skills.png"))
    assert os.path.isfile(os.path.join(run_dir(args), "checkpoint.pt"))


@pytest.mark.parametrize("argv, words", [
    (["--algo", "lsd"], ["--algo 'lsd'", "rest, rest-parallel, diayn"]),
    (["--algo", "diayn", "--init-from", "runs/x"], ["--init-from", "diayn"]),
])
def test_an_unknown_algorithm_or_a_misplaced_option_is_refused_in_one_line(argv, words):
    """An algorithm is a row of ALGORITHMS: any other name, or an option its row cannot take, gets one clear line."""
    result = run_cli(*argv)
    assert result.returncode == 2 and "Traceback" not in result.stderr and len(result.stderr.splitlines()) == 1
    for word in words:
        assert word in result.stderr


@pytest.mark.parametrize("error", ["sum", "mean"])
@pytest.mark.parametrize("hard_min", [False, True])
def test_each_sample_is_paid_eq7_of_the_other_skills_rnd_errors_on_its_next_state(error, hard_min):
    """Eq. 7 (Eq. 6 with --hard-min) on a batch that mixes skills (the parallel schedule): sample b of skill z_b is
    paid rest_reward of every pair's ||f^_j(s'_b) - f_j(s'_b)||^2, its own pair excluded."""
    torch.manual_seed(0)
    rnds = [rest.RNDPair(2, 16, 5, 3.0, error) for _ in range(4)]
    for rnd in rnds:
        rnd.obs_rms.update(torch.rand(50, 2) * torch.rand(2))
    obs, z = torch.rand(30, 2), torch.randint(4, (30,))
    args = rest.resolve_args(rest.Args(algo="rest-parallel", alpha=2.0, hard_min=hard_min, num_skills=4))
    model = rest.SkillRNDs(args, 2, "cpu")
    model.networks = rnds
    reward = model.reward(obs, obs, z, None)
    with torch.no_grad():
        errors = torch.stack([rnd.rnd_error(obs) for rnd in rnds])
        expected = torch.stack([rest.rest_reward(errors[:, b:b + 1], int(z[b]), 2.0, hard_min)[0] for b in range(30)])
    assert torch.allclose(reward, expected, rtol=1e-5, atol=1e-6)


def test_baselines_are_the_papers_shared_network_and_rest_independent_ones():
    """Section 4: DIAYN and DADS condition one network on z; ReST (and DIAYN-i / DADS-i) use one network per skill."""
    for algo, shared in (("rest", False), ("diayn", True), ("dads", True), ("diayn-i", False), ("ppo", False)):
        args = rest.resolve_args(rest.Args(algo=algo))
        envs = rest.make_envs(args, 1)
        views = rest.Views(args.env_id, envs.single_observation_space)
        training = rest.new_training_state(args, views, envs.single_action_space, "cpu")
        assert rest.ALGORITHMS[algo].shared == shared
        assert len(training.skills) == (1 if shared else args.num_skills)


def test_ppo_ratio_starts_at_one_on_the_rollout_it_was_collected_with(tmp_path, monkeypatch):
    """PPO's clipped ratio pi/pi_old must be 1 before the first step: the normaliser may not move between rollout and update."""
    original, ratios = rest.ppo_update, []

    def check(args, skill, optimizer, obs, actions, logprobs, *a, **k):
        with torch.no_grad():
            ratios.append((reference_log_prob(skill, obs, actions) - logprobs).abs().max().item())
        return original(args, skill, optimizer, obs, actions, logprobs, *a, **k)

    monkeypatch.setattr(rest, "ppo_update", check)
    rest.main(small_args(tmp_path))
    assert len(ratios) > 0 and max(ratios) < 1e-5


@pytest.mark.parametrize("seed", [1, 5])
def test_deep_rest_on_the_grid_world_ends_at_an_exact_rest_fixed_point(tmp_path, seed):
    """Cross-check with gridworld.py (Sec. 3.2): every learned greedy path is an exact best response to the others under Eq. 7 with a perfect RND (Eq. 8)."""
    import gridworld
    args = rest.Args(env_id="GridWorld2x2-v0", num_skills=2, seed=seed, eval_every_rounds=1000,
                     runs_dir=str(tmp_path), run_name=f"grid{seed}")
    paths = [tuple(p) for p in rest.main(args)["greedy_paths"]]
    world = gridworld.GridWorld()
    assert all(world.is_legal(p) for p in paths)
    for skill, path in enumerate(paths):
        reward = gridworld.rest_reward(world, paths, skill, alpha=1.0)
        assert gridworld.best_response(world, reward, incumbent=path) == path
    assert gridworld.coverage(world, paths) >= 0.75  # every fixed point of this world covers 3 or 4 states


def test_dads_fit_uses_the_own_skill_term_of_the_n_way_log_likelihood():
    """DADS's fit (its own skill's log q only) equals the gathered N-way log q the reward uses."""
    torch.manual_seed(0)
    model = rest.SkillDynamics(2, 10, 32)
    obs, next_obs, z = torch.rand(300, 2), torch.rand(300, 2), torch.randint(10, (300,))
    model.update_statistics(obs, next_obs)
    with torch.no_grad():
        expected = -model.log_q(obs, next_obs).gather(1, z[:, None]).mean()
        assert torch.allclose(model.loss(obs, next_obs, z), expected, atol=1e-6)


@pytest.mark.parametrize("env_id", ["DoorMaze-v0", "GridWorld2x2-v0", "Hopper-v4"])
@pytest.mark.parametrize("algo", ["rest-parallel", "diayn", "rest"])
def test_act_gives_every_env_its_own_skill_s_action_log_prob_and_value(env_id, algo):
    """One act() for rollouts, evaluation and videos: each env's log-prob and value are its own skill's network's
    (the parallel schedule mixes skills in one batch), a seeded generator repeats its actions, greedy is the mode."""
    torch.manual_seed(0)
    args, shared = rest.resolve_args(rest.Args(env_id=env_id, algo=algo)), rest.ALGORITHMS[algo].shared
    envs = rest.make_envs(args, 2)
    views = rest.Views(env_id, envs.single_observation_space)
    training = rest.new_training_state(args, views, envs.single_action_space, "cpu")
    for skill in training.skills:  # different networks and normalisers
        for p in skill.parameters():
            p.data += 0.3 * torch.randn_like(p)
        skill.obs_rms.update(torch.randn(50, policy_dim(args, views.policy_dim)) * 2 + 1)
    z = torch.full((64,), 2) if rest.ALGORITHMS[algo].schedule == "recurrent" else torch.randint(args.num_skills, (64,))
    obs = torch.rand(64, views.policy_dim)
    action, logprob, value, env_action = rest.act(args, training.skills, obs, z, torch.Generator().manual_seed(3))
    again = rest.act(args, training.skills, obs, z, torch.Generator().manual_seed(3))
    assert all(torch.equal(a, b) if isinstance(a, torch.Tensor) else np.array_equal(a, b)
               for a, b in zip((action, logprob, value, env_action), again))
    greedy = rest.act(args, training.skills, obs, z, greedy=True)[0]
    for e in range(64):  # each env's numbers are its own skill's network's
        skill = training.skills[0 if shared else int(z[e])]
        x = rest.policy_input(args, obs[e:e + 1], z[e:e + 1])
        with torch.no_grad():
            assert torch.allclose(reference_log_prob(skill, x, action[e:e + 1]), logprob[e:e + 1], atol=1e-5)
            assert torch.allclose(skill.value(x), value[e:e + 1], atol=1e-5)
            out = skill.actor(skill.obs_rms.normalize(x))
            mode = out.argmax(-1) if skill.discrete else out
            assert torch.allclose(greedy[e:e + 1].to(out.dtype), mode.to(out.dtype), atol=1e-6)
    if not training.skills[0].discrete:  # the env gets the action clipped to its box
        assert np.array_equal(env_action, np.clip(action.numpy(), envs.single_action_space.low,
                                                  envs.single_action_space.high))
    envs.close()


def reference_log_prob(skill, obs, actions):
    """log pi(a|s) from torch.distributions directly (Categorical, or Normal summed over action dims), the
    reference for rest.py's log_prob."""
    out = skill.actor(skill.obs_rms.normalize(obs))
    if skill.discrete:
        return torch.distributions.Categorical(logits=out).log_prob(actions)
    return torch.distributions.Normal(out, skill.actor_logstd.exp()).log_prob(actions).sum(-1)


@pytest.mark.parametrize("env_id", ["Hopper-v4", "GridWorld2x2-v0"])
def test_log_prob_entropy_is_torch_distributions_log_prob_and_entropy(env_id):
    """The one written-out Gaussian (and the Categorical) that act() and the PPO update share: log pi(a|s) and the
    entropy equal torch.distributions' Normal (summed over action dims) and Categorical."""
    torch.manual_seed(0)
    args = rest.resolve_args(rest.Args(env_id=env_id))
    envs = rest.make_envs(args, 1)
    views = rest.Views(env_id, envs.single_observation_space)
    skill = rest.new_training_state(args, views, envs.single_action_space, "cpu").skills[0]
    with torch.no_grad():
        if not skill.discrete:  # a log std other than the initial 0
            skill.actor_logstd.data += torch.randn_like(skill.actor_logstd)
        x = torch.randn(50, views.policy_dim)
        out = skill.actor(x)
        if skill.discrete:
            reference, actions = torch.distributions.Categorical(logits=out), torch.randint(out.shape[1], (50,))
            want = reference.log_prob(actions), reference.entropy()
        else:
            reference, actions = torch.distributions.Normal(out, skill.actor_logstd.exp()), torch.randn(50, out.shape[1])
            want = reference.log_prob(actions).sum(-1), reference.entropy().sum(-1)
        got = rest.log_prob(skill.policy_output(x), actions, skill.discrete, entropy=True)  # what ppo_update computes
        acting = rest.log_prob(skill.policy_output(x), actions, skill.discrete)  # what act() computes
    for g, w in zip(got, want):
        assert torch.allclose(g, w.expand_as(g), atol=1e-5)
    assert torch.equal(acting, got[0])
    envs.close()


def test_the_policy_networks_forward_is_their_layers_one_after_another_bit_for_bit():
    """TanhMLP's forward calls the layers' functions itself: the same numbers as calling each layer module in turn,
    with the same gradients."""
    torch.manual_seed(0)
    network, x = rest.TanhMLP(7, 64, 3, 0.01), torch.randn(33, 7)
    by_modules = x
    for layer in network:
        by_modules = layer(by_modules)
    assert torch.equal(network(x), by_modules)
    grads = [torch.autograd.grad(out.square().sum(), network.parameters()) for out in (network(x), by_modules)]
    assert all(torch.equal(a, b) for a, b in zip(*grads))


def policy_dim(args, dim):
    return dim + (args.num_skills if rest.ALGORITHMS[args.algo].shared else 0)


@pytest.mark.parametrize("env_id", ["Hopper-v4", "GridWorld2x2-v0", "DoorMaze-v0"])
def test_envs_autoreset_on_the_same_step_and_rollouts_keep_the_real_last_observation(env_id):
    """Same-step autoreset (gymnasium's SyncVectorEnv, mazes.py's batched env): where an episode ends, the env
    returns the next episode's first observation and the rollout's s_{t+1} is the real last one."""
    from gymnasium.vector import AutoresetMode
    args = rest.resolve_args(rest.Args(env_id=env_id))
    envs = rest.make_envs(args, 3)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    views = rest.Views(env_id, envs.single_observation_space)
    first = views.encode(envs.reset(seed=7)[0])
    envs.action_space.seed(0)
    ends = 0
    for _ in range(300):
        raw, _, terminated, truncated, info = envs.step(envs.action_space.sample())
        obs = views.encode(raw)
        real = views.real_next(obs, info)
        done = terminated | truncated
        assert np.array_equal(real[~done], obs[~done])
        if done.any():
            ends += 1
            assert np.array_equal(real[done], views.encode(np.stack(info["final_obs"][done])))
            if env_id != "Hopper-v4":  # a deterministic start: the reset observation is the first one again
                assert np.array_equal(obs[done], first[done])
    assert ends > 0  # episodes did end (Hopper falls, the grid world's horizon is 2, the maze's 50)
    envs.close()


def test_seed_zero_trains(tmp_path):
    """--seed 0 is a valid seed: Algorithm 1's initial RND phase (blocks -1..-N) must not hand the env a negative seed."""
    args = small_args(tmp_path, seed=0)
    assert all(0 <= rest.seed_of(args, "block", -1 - skill) < 2**32 for skill in range(args.num_skills))
    result = rest.main(args)
    assert 0.0 <= result["state_coverage"] <= 1.0


def test_parallel_schedules_initial_rnd_phase_keeps_each_skill_for_its_whole_rollout(tmp_path, monkeypatch):
    """Algorithm 1's first loop: skill i collects its own samples even with --algo rest-parallel, where episodes
    ending mid-rollout (Hopper falls) would otherwise draw a new z ~ p(z)."""
    original, skills_seen = rest.collect_rollout, []

    def spy(args, training, *a, **k):
        rollout = original(args, training, *a, **k)
        if not training.initialised:
            skills_seen.append(rollout.z.unique().tolist())
        return rollout

    monkeypatch.setattr(rest, "collect_rollout", spy)
    rest.main(small_args(tmp_path, env_id="Hopper-v4", algo="rest-parallel", num_envs=2, num_steps=64,
                         total_timesteps=2 * 64 * 5, eval_every_rounds=1000))
    assert skills_seen == [[0], [1], [2]]


def test_the_authors_rnd_pair_is_two_tanh_mlps_whose_target_stays_fixed():
    """--rnd-target authors: target and predictor are two tanh MLPs of the same shape (the authors' code, hidden 512,
    5 outputs), independently initialised; a fit changes the predictor only and lowers the error on what it saw."""
    torch.manual_seed(0)
    rnd = rest.RNDPair(2, 512, 5, 3.0, "mean", target="authors")
    for net in (rnd.target_mlp, rnd.predictor):
        assert [type(m) for m in net] == [nn.Linear, nn.Tanh, nn.Linear, nn.Tanh, nn.Linear]
        assert [tuple(m.weight.shape) for m in net[::2]] == [(512, 2), (512, 512), (5, 512)]
    assert not torch.equal(rnd.target_mlp[0].weight, rnd.predictor[0].weight)
    assert not hasattr(rnd, "target_in")
    target_before = {k: v.clone() for k, v in rnd.target_mlp.state_dict().items()}
    args = rest.resolve_args(rest.Args(model_learning_rate=1e-2, model_steps=80))
    model = rest.RewardModel(args, [rnd])
    obs = torch.rand(64, 2) * 0.3
    before = rnd.rnd_error(obs).mean().item()
    model.fit(obs, obs, torch.zeros(64, dtype=torch.long), torch.zeros(1, 64, dtype=torch.bool))
    with torch.no_grad():
        after = rnd.rnd_error(obs).mean().item()
    assert after < before / 10
    assert all(torch.equal(v, target_before[k]) for k, v in rnd.target_mlp.state_dict().items())
    x = rnd.obs_rms.normalize(obs, clip=5.0)
    with torch.no_grad():
        assert torch.allclose(rnd.rnd_error(obs), ((rnd.predictor(x) - rnd.target_mlp(x)) ** 2).mean(-1))


def test_a_rest_run_with_the_authors_rnd_trains_resumes_and_evaluates_alike(tmp_path, monkeypatch):
    """The authors' RND is a setting of the one ReST: its run checkpoints with its own networks, --resume ends where
    the whole run ends and --eval of its checkpoint gives its eval.json again; the default target is another run."""
    flags = dict(rnd_target="authors", model_hidden=32, rnd_output_dim=5, rnd_error="mean")
    whole = small_args(tmp_path, run_name="whole", **flags)
    expected = rest.main(whole)
    killed = small_args(tmp_path, run_name="killed", **flags)
    killed_after_four_checkpoints(killed, monkeypatch)
    assert rest.main(rest.Args(resume=run_dir(killed))) == expected
    assert rest.main(rest.Args(eval=run_dir(whole)))["state_coverage_repeats"] == expected["state_coverage_repeats"]
    args, training, _ = rest.load_run(run_dir(whole))
    assert args.rnd_target == "authors" and hasattr(training.reward_model.networks[0], "target_mlp")
    ours = rest.main(small_args(tmp_path, run_name="ours", **{**flags, "rnd_target": "features"}))
    assert ours["mutual_information_repeats"] != expected["mutual_information_repeats"]
