"""Smoke tests of the speed benchmarks against another version of rest.py: with tiny budgets, train_sps.py and
mujoco_sps.py time this rest.py against HEAD's (its own tree from git) in alternating processes and print the ratio;
maze_step.py prints its ratio too. No speed is asserted: the machine's load decides those."""

import os
import re
import subprocess
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BENCHMARKS = os.path.join(ROOT, "benchmarks")
RATIO = re.compile(r"this rest\.py / HEAD's: \d+\.\d{3}x \+- \d+\.\d{3} \(mean \+- std over (\d) alternating pairs")


def benchmark(script, *argv, timeout=600):
    result = subprocess.run([sys.executable, os.path.join(BENCHMARKS, script), *argv], capture_output=True, text=True,
                            cwd=ROOT, timeout=timeout)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout


def test_train_sps_splits_one_run_and_times_this_rest_py_against_heads_alternately():
    """N = 2, the initial RND phase and a few PPO iterations of 32 envs (--flags: both versions' runs); two runs of
    each version, baseline first, then this first."""
    out = benchmark("train_sps.py", "--num-skills", "2", "--total-timesteps", "9600", "--baseline", "HEAD",
                    "--flags=--num-envs 32")
    assert "--seed 1 --num-envs 32" in out.splitlines()[0], out
    for part in ("collect_rollout", "ppo_iteration", "reward_model.fit", "evaluate", "the rest"):
        assert re.search(rf"{re.escape(part)}.* s +\d+\.\d% of wall", out), part
    sides = re.findall(r"repeat (\d), (baseline|this) ", out)
    assert sides == [("1", "baseline"), ("1", "this"), ("2", "this"), ("2", "baseline")]
    assert RATIO.search(out).group(1) == "2", out


def test_train_sps_runs_the_baseline_with_its_own_flags():
    """DIAYN-i, one run of each version, the baseline's run in the flags that --baseline-flags gives."""
    out = benchmark("train_sps.py", "--algo", "diayn-i", "--num-skills", "2", "--total-timesteps", "9600",
                    "--baseline", "HEAD", "--repeats", "1",
                    "--baseline-flags=--env-id DoorMaze-v0 --algo diayn-i --num-skills 2 --total-timesteps 9600")
    assert out.startswith("DIAYN-i on DoorMaze-v0")
    assert "(baseline: --env-id DoorMaze-v0 --algo diayn-i" in out and RATIO.search(out).group(1) == "1", out


def test_mujoco_sps_measures_the_raw_env_both_settings_and_this_rest_py_against_heads():
    out = benchmark("mujoco_sps.py", "--num-skills", "2", "--total-timesteps", "6144", "--baseline", "HEAD",
                    "--repeats", "1")
    for line in ("raw env, random actions", "ReST, CleanRL settings", "ReST, rest.py defaults", "SyncVectorEnv / bare"):
        assert line in out, line
    assert RATIO.search(out).group(1) == "1", out


def test_a_baseline_that_is_no_git_revision_is_refused_with_one_line_before_any_run():
    for script in ("train_sps.py", "mujoco_sps.py"):
        result = subprocess.run([sys.executable, os.path.join(BENCHMARKS, script), "--baseline", "no-such-revision"],
                                capture_output=True, text=True, cwd=ROOT, timeout=120)
        assert result.returncode == 2 and result.stdout == ""
        assert result.stderr.strip().splitlines() == [f"{script}: error: --baseline 'no-such-revision': fatal: "
                                                      "not a valid object name: no-such-revision"], result.stderr


def test_maze_step_prints_the_batched_envs_ratio_to_sync_vector_env():
    out = benchmark("maze_step.py", "--maze", "DoorMaze", "--num-envs", "4", "--steps", "20", "--repeats", "1")
    assert re.search(r"ratio +\d+(\.\d)?x", out), out


def test_the_docs_table_of_equivalence_links_is_benchmarks_equivalent_json():
    """docs/speed.md lists every recorded equivalence link, and each record's output ends exactly equal on the nine
    families the page names."""
    import json
    with open(os.path.join(ROOT, "benchmarks", "equivalent.json")) as f:
        links = json.load(f)["equivalent"]
    with open(os.path.join(ROOT, "docs", "speed.md")) as f:
        text = f.read()
    rows = text[text.index("| link | what the newer code changed |"):].splitlines()[2:]
    shown = [row.split(" | ")[0].strip("| ") for row in rows[:next(i for i, row in enumerate(rows) if not row)]]
    assert shown == [f"{link['from'][:8]} -> {link['to'][:8]}" for link in links]
    for link in links:
        assert link["output"].rstrip().endswith("every family exactly equal")
        assert link["output"].count("largest relative difference 0\n") == 9


@pytest.mark.parametrize("command", [["maze_step.py", "--num-envs", "0"], ["maze_step.py", "--repeats", "0"],
                                     ["maze_step.py", "--maze", "NoSuchMaze"], ["maze_step.py", "--steps", "x"],
                                     ["equivalence.py", "--baseline", "no-such-revision", "--flags=--env-id DoorMaze-v0"]])
def test_a_benchmark_refuses_a_bad_value_in_one_line(command, tmp_path):
    """A bad value stops a benchmark at once with one line naming it and exit status 2, never a traceback."""
    done = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", command[0]), *command[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(command[0] + ": error:") and command[2].split()[0] in lines[0]
