"""Smoke tests of the speed benchmarks against another version of rest.py: with tiny budgets, train_sps.py and
mujoco_sps.py time this rest.py against HEAD's (its own tree from git) in alternating processes and print the ratio;
maze_step.py prints its ratio too. No speed is asserted: the machine's load decides those. And what equivalence.py
records: the docs' table of its links, and the links it appends."""

import json
import os
import re
import shutil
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
    """docs/speed.md lists every recorded equivalence link (one with a study's own files in its ids names them), and
    each record's output ends exactly equal on the nine families the page names."""
    with open(os.path.join(ROOT, "benchmarks", "equivalent.json")) as f:
        links = json.load(f)["equivalent"]
    with open(os.path.join(ROOT, "docs", "speed.md")) as f:
        text = f.read()
    rows = text[text.index("| link | what the newer code changed |"):].splitlines()[2:]
    rows = rows[:next(i for i, row in enumerate(rows) if not row)]
    assert [row.split(" | ")[0].strip("| ") for row in rows] == [f"{link['from'][:8]} -> {link['to'][:8]}"
                                                                 for link in links]
    for row, link in zip(rows, links):
        assert all(f"`{name}`" in row for name in link.get("extra", [])), row
    for link in links:
        assert link["output"].rstrip().endswith("every family exactly equal")
        assert link["output"].count("largest relative difference 0\n") == 9


def equivalence_module(monkeypatch):
    monkeypatch.syspath_prepend(BENCHMARKS)
    import equivalence
    return equivalence


def test_record_links_the_ids_with_a_study_s_own_files_where_both_trees_hold_the_same_files(tmp_path, monkeypatch):
    """A recorded equivalence also links the two trees' ids with the downstream study's own file
    (studies/downstream.py, which its runs' ids include), so that its recorded runs are this code's own; where that
    file differs between the trees, only the plain ids are linked."""
    equivalence, downstream = equivalence_module(monkeypatch), ("studies/downstream.py",)
    import runs
    assert downstream in equivalence.study_files()  # read from the studies' runner.Job(..., code=...) calls
    assert equivalence.training_code(ROOT, downstream) == runs.training_code(extra=downstream)  # the tree's own runs.py
    trees = {side: tmp_path / side for side in ("this", "baseline")}
    for tree in trees.values():
        for name in (*runs.TRAINING_CODE, *downstream):
            (tree / name).parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(os.path.join(ROOT, name), tree / name)
    with open(trees["this"] / "rest.py", "a") as f:
        f.write("# a change that trains the same networks\n")
    monkeypatch.setattr(equivalence, "training_code", lambda tree, extra=(): runs.training_code(str(tree), extra))
    ids = {side: (runs.training_code(str(tree)), runs.training_code(str(tree), downstream))
           for side, tree in trees.items()}
    assert len({code for pair in ids.values() for code in pair}) == 4

    def links():
        return equivalence.links(str(trees["this"]), str(trees["baseline"]), (ids["this"][0], ids["baseline"][0]),
                                 "command", "output")
    assert links() == [{"from": ids["baseline"][0], "to": ids["this"][0], "command": "command", "output": "output"},
                       {"from": ids["baseline"][1], "to": ids["this"][1], "extra": list(downstream),
                        "command": "command", "output": "output"}]
    with open(trees["this"] / downstream[0], "a") as f:
        f.write("# another goal task\n")
    assert links() == [{"from": ids["baseline"][0], "to": ids["this"][0], "command": "command", "output": "output"}]


def test_record_appends_every_link_while_the_baseline_tree_is_there(tmp_path, monkeypatch, capsys):
    """--record appends each link `links` makes (the plain ids, then the study files' ones) to the record, computed
    while the baseline's tree still exists; the families' training is stubbed: every network equal."""
    equivalence = equivalence_module(monkeypatch)
    record = tmp_path / "equivalent.json"
    record.write_text(json.dumps({"equivalent": [{"from": "a", "to": "b"}]}))
    monkeypatch.setattr(equivalence, "RECORD", str(record))
    monkeypatch.setattr(equivalence, "training_code", lambda tree, extra=(): "id of " + os.path.basename(tree))
    networks = [{"weight": equivalence.torch.ones(2)}]
    monkeypatch.setattr(equivalence, "train", lambda folder, flags, work: (networks, {"env_steps": 1}))
    made = [{"from": "c", "to": "d"}, {"from": "e", "to": "f", "extra": ["studies/downstream.py"]}]

    def links(this, baseline, codes, command, output):
        assert this == equivalence.ROOT and os.path.isfile(os.path.join(baseline, "rest.py"))
        assert codes == ("id of " + os.path.basename(equivalence.ROOT), "id of baseline")
        assert command.startswith("python benchmarks/equivalence.py") and output.endswith("every family exactly equal")
        return made

    monkeypatch.setattr(equivalence, "links", links)
    monkeypatch.setattr(sys, "argv", ["equivalence.py", "--baseline", "HEAD", "--record", "--flags=--algo rest"])
    assert equivalence.main(equivalence.Options(baseline="HEAD", flags=["--algo rest"], record=True))
    assert json.loads(record.read_text())["equivalent"] == [{"from": "a", "to": "b"}, *made]
    assert "c -> d, e -> f with studies/downstream.py" in capsys.readouterr().out


@pytest.mark.parametrize("command", [["maze_step.py", "--num-envs", "0"], ["maze_step.py", "--repeats", "0"],
                                     ["maze_step.py", "--maze", "NoSuchMaze"], ["maze_step.py", "--steps", "x"],
                                     ["maze_step.py", "--num-envs", "1000000000"],
                                     ["equivalence.py", "--baseline", "no-such-revision", "--flags=--env-id DoorMaze-v0"],
                                     ["equivalence.py", "--flags", "'", "--baseline", "HEAD"],
                                     ["train_sps.py", "--flags", "'"], ["code_paths_sps.py", "--repeats", "0"],
                                     ["skills_sps.py", "--num-skills-list", "2000", "--algos", "rest"]])
def test_a_benchmark_refuses_a_bad_value_in_one_line(command, tmp_path):
    """A bad value stops a benchmark at once with one line naming it and exit status 2, never a traceback."""
    done = subprocess.run([sys.executable, os.path.join(ROOT, "benchmarks", command[0]), *command[1:]], cwd=tmp_path,
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
    lines = [line for line in done.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith(command[0] + ": error:") and command[2].split()[0] in lines[0]
