"""studies/tabular_study.py: the exact tabular model (gridworld.py) on many small worlds, ReST against parallel
training; its results file names the code that computed it."""

import json
import os
import subprocess
import sys

import pytest

from runs import git_blob

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = os.path.join(ROOT, "studies", "tabular_study.py")


def test_a_small_study_records_every_family_and_the_code_that_computed_it(tmp_path):
    """The 2x2 family is exhaustive (81 pairs of first rollouts, as Section 3.1 enumerates), the others have --worlds
    worlds; the file records the settings, gridworld.py's blob and the fixed code paths."""
    out = tmp_path / "tabular.png"
    ran = subprocess.run([sys.executable, SCRIPT, "--worlds", "12", "--out", str(out)], capture_output=True,
                         text=True, timeout=300)
    assert ran.returncode == 0, ran.stderr
    report = json.loads(out.with_suffix(".json").read_text())
    assert report["args"] == dict(worlds=12, seed=0, alpha=1.0, hard_min=False, max_rounds=100)
    assert report["gridworld_py"] == git_blob(os.path.join(ROOT, "gridworld.py"))
    assert report["code_paths"]["fixed"] is True
    worlds = [family["worlds"] for family in report["families"].values()]
    assert worlds == [81, 12, 12, 12, 12]
    # the exhaustive family does not depend on --worlds or the seed: it is the shipped study's, share for share
    with open(os.path.join(ROOT, "results", "tabular_study.json")) as f:
        shipped = json.load(f)["families"]
    first = next(iter(report["families"]))
    assert report["families"][first] == shipped[first]
    assert out.is_file()


@pytest.mark.parametrize("alpha", ["0", "inf"])
def test_a_bad_value_is_refused_in_one_line_naming_it(tmp_path, alpha):
    ran = subprocess.run([sys.executable, SCRIPT, "--alpha", alpha, "--out", str(tmp_path / "t.png")],
                         capture_output=True, text=True, timeout=120)
    assert ran.returncode == 2 and ran.stderr.strip().splitlines() == [
        f"tabular_study.py: error: --alpha {float(alpha)} (must be positive and finite)"]
    assert not (tmp_path / "t.json").exists()
