"""studies/locomotion.py: robots x algorithms x seeds from one command, intervals over seeds, Figure 6, the
evaluation-only checkpoints, and --skip-existing."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from cli import refused_cli

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "locomotion.py")
TINY = ["--rest-args=--num-skills 2 --num-envs 1 --num-steps 128 --num-minibatches 4 --update-epochs 2 "
        "--model-steps 3 --epochs-per-skill 1"]
RUNS = ["--env-ids", "Hopper-v4", "--algos", "rest", "diayn", "--ship-checkpoints", *TINY]
STUDY = [*RUNS, "--seeds", "1", "2", "--total-timesteps", "640"]


def study(tmp_path, *argv):
    done = subprocess.run([sys.executable, SCRIPT, *argv], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stdout + done.stderr
    with open(tmp_path / "results" / "locomotion.json") as f:
        return json.load(f), done.stdout


@pytest.fixture(scope="module")
def studied(tmp_path_factory):
    """One finished STUDY, shared: a test that runs more in its folder copies it first."""
    folder = tmp_path_factory.mktemp("studied")
    study(folder, *STUDY)
    return folder


def copy_of(studied, tmp_path):
    shutil.copytree(studied, tmp_path, dirs_exist_ok=True)
    return tmp_path


def test_study_writes_intervals_figure_6_and_checkpoints_that_evaluate_to_the_same_numbers(studied, tmp_path):
    tmp_path = copy_of(studied, tmp_path)  # --eval below writes the checkpoint's eval.json again
    with open(tmp_path / "results" / "locomotion.json") as f:
        report = json.load(f)
    assert [(r["algo"], r["seed"]) for r in report["runs"]] == [("rest", 1), ("diayn", 1), ("rest", 2), ("diayn", 2)]
    for algo, cell in report["summary"]["Hopper-v4"].items():
        runs = [r for r in report["runs"] if r["algo"] == algo]
        coverage = cell["x_coverage"]
        assert coverage["per_seed"] == [r["x_coverage"] for r in runs]
        assert coverage["ci95"][0] <= coverage["mean"] <= coverage["ci95"][1]
        assert cell["forward"] + cell["backward"] + cell["in_place"] == 2 * 2  # 2 skills x 2 seeds
        assert all(r["env_steps"] == 640 and len(r["max_abs_x"]) == 2 for r in runs)
    assert (tmp_path / "results" / "figure6.png").stat().st_size > 10_000
    exported = tmp_path / "results" / "checkpoints" / "Hopper-v4__rest"
    with open(exported / "eval.json") as f:
        trained = json.load(f)
    assert trained["x_coverage"] == report["runs"][0]["x_coverage"]
    again = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--eval", str(exported)], cwd=tmp_path,
                           capture_output=True, text=True, timeout=300)
    assert again.returncode == 0, again.stderr
    with open(exported / "eval.json") as f:
        assert json.load(f) == trained
    refused = subprocess.run([sys.executable, os.path.join(ROOT, "rest.py"), "--resume", str(exported)],
                             cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "evaluation-only" in refused.stderr and "Traceback" not in refused.stderr


def test_skip_existing_reuses_finished_runs_from_the_results_file_and_reruns_the_others(studied, tmp_path):
    """A killed study keeps each finished run in results/locomotion.json (written as soon as it finished): with
    --skip-existing those are reused, even where the run folders are gone, and only the others run."""
    tmp_path = copy_of(studied, tmp_path)
    path = tmp_path / "results" / "locomotion.json"
    with open(path) as f:
        report = json.load(f)
    first = report["runs"][0]
    assert (first["algo"], first["seed"]) == ("rest", 1)
    with open(path, "w") as f:  # the study killed after its first run: that run's entry only, no run folders
        json.dump(dict(report, runs=[first]), f)
    shutil.rmtree(tmp_path / "runs")
    again, out = study(tmp_path, *STUDY, "--skip-existing")
    reused = [line.split(":")[0] for line in out.splitlines() if line.endswith("(reused)")]
    assert reused == ["Hopper-v4 rest 1"] and len(again["runs"]) == 4
    assert again["runs"][0] == first
    assert [{k: v for k, v in run.items() if k != "seconds"} for run in again["runs"][1:]] == [
        {k: v for k, v in run.items() if k != "seconds"} for run in report["runs"][1:]]  # deterministic on the CPU
    shutil.rmtree(tmp_path / "runs")
    shutil.rmtree(tmp_path / "results" / "checkpoints" / "Hopper-v4__diayn")  # a first seed's run not shipped
    _, out = study(tmp_path, *STUDY, "--skip-existing")
    reused = [line.split(":")[0] for line in out.splitlines() if line.endswith("(reused)")]
    assert sorted(reused) == ["Hopper-v4 diayn 2", "Hopper-v4 rest 1", "Hopper-v4 rest 2"]  # diayn 1 runs again


def test_a_study_at_other_settings_keeps_the_shipped_checkpoints_and_its_own_entries(studied, tmp_path):
    """A quick study at another budget (without --ship-checkpoints) reuses none of the other budget's runs, even with
    --skip-existing, adds its entries beside the others and never replaces results/checkpoints; each budget's
    summary counts only its own runs."""
    tmp_path = copy_of(studied, tmp_path)
    shipped = (tmp_path / "results" / "checkpoints" / "Hopper-v4__rest" / "eval.json").read_bytes()
    quick = [arg for arg in RUNS if arg != "--ship-checkpoints"]
    other, out = study(tmp_path, *quick, "--seeds", "1", "--total-timesteps", "768", "--skip-existing")
    assert "(reused)" not in out
    assert (tmp_path / "results" / "checkpoints" / "Hopper-v4__rest" / "eval.json").read_bytes() == shipped
    assert len(other["runs"]) == 4 + 2 and other["summary"]["Hopper-v4"]["rest"]["seeds"] == [1]
    assert [(s["total_timesteps"], s["summary"]["Hopper-v4"]["rest"]["seeds"]) for s in other["summaries"]] == [
        (640, [1, 2]), (768, [1])]  # every budget in the file, each over its own runs
    assert sorted(r["total_timesteps"] for r in other["runs"]) == [640] * 4 + [768] * 2
    assert all(r["env_steps"] == 768 for r in other["runs"] if r["total_timesteps"] == 768)



def test_only_seed_1_s_runs_are_shipped_whatever_seed_comes_first(studied, tmp_path):
    """results/checkpoints holds seed 1's runs (finetune.py, figure5.py and notebook 03 say so): a study of other
    seeds alone, even one that ships, leaves them and Figure 6 (drawn from them) as they are."""
    tmp_path = copy_of(studied, tmp_path)
    shipped = {algo: (tmp_path / "results" / "checkpoints" / f"Hopper-v4__{algo}" / "checkpoint.pt").read_bytes()
               for algo in ("rest", "diayn")}
    figure = (tmp_path / "results" / "figure6.png").read_bytes()
    report, _ = study(tmp_path, *RUNS, "--seeds", "3", "--total-timesteps", "640", "--skip-existing")
    assert sorted(r["seed"] for r in report["runs"]) == [1, 1, 2, 2, 3, 3]
    for algo, saved in shipped.items():
        assert (tmp_path / "results" / "checkpoints" / f"Hopper-v4__{algo}" / "checkpoint.pt").read_bytes() == saved
    assert (tmp_path / "results" / "figure6.png").read_bytes() == figure

@pytest.mark.parametrize("env_id", ["DoorMaze-v0", "Nope-v0"])
def test_refuses_an_env_that_is_not_a_robot(tmp_path, env_id):
    done = subprocess.run([sys.executable, SCRIPT, "--env-ids", env_id], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120)
    assert env_id in refused_cli(done)


def test_robots_besides_the_paper_s_three_get_their_own_figure_and_leave_figure_6_alone():
    sys.path.insert(0, os.path.join(ROOT, "studies"))
    import locomotion
    assert locomotion.figure_path(locomotion.Args()) == "results/figure6.png"
    assert locomotion.figure_path(locomotion.Args(env_ids=("Walker2d-v4",))) == "results/figure6.png"
    assert locomotion.figure_path(locomotion.Args(env_ids=("Ant-v5",))) == "results/figure6_ant.png"
    assert locomotion.figure_path(locomotion.Args(env_ids=("Ant-v5", "Hopper-v4"))) == "results/figure6_ant_hopper.png"


def test_a_run_that_fails_is_named_with_its_log_and_the_study_exits_1(tmp_path):
    """A run whose rest.py stops with an error (exit 2: its folder lies inside another run, which the study cannot
    see before it starts) is printed as FAILED with its log's end, listed in the results file's failed runs by robot,
    algorithm and seed, and the study exits 1."""
    outer = tmp_path / "runs" / "locomotion" / "Hopper-v4" / "rest"
    outer.mkdir(parents=True)
    (outer / "eval.json").write_text("{}")
    done = subprocess.run([sys.executable, SCRIPT, "--env-ids", "Hopper-v4", "--algos", "rest", "--seeds", "1"],
                          cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert done.returncode == 1, done.stdout + done.stderr
    assert "FAILED Hopper-v4 rest 1 (exit 2)" in done.stdout and "is inside the run" in done.stdout
    assert "Hopper-v4 rest 1: failed" in done.stdout and "Traceback" not in done.stdout + done.stderr
    with open(tmp_path / "results" / "locomotion.json") as f:
        assert json.load(f)["failed"] == [dict(env_id="Hopper-v4", algo="rest", seed=1)]
