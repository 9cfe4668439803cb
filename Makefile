# Three entry points: `make run` (the main job), `make test` (the whole suite) and `make notebooks`
# (JupyterLab on the classroom notebooks). Each creates .venv from the pinned requirements on first use;
# `make test` and `make notebooks` add the notebooks' extra (requirements-notebooks.txt: JupyterLab);
# `make test` also adds the cluster extra (requirements-ray.txt: Ray, for the studies' --ray-address), and runs
# the suite on every core (pytest-xdist: one test file per worker, so a file's shared fixtures are built once).
#
# `make run` trains ReST on DoorMaze into a new folder each time it is typed (runs/make-run-1, -2, ...), then
# says where the run is and what its numbers mean. ARGS passes rest.py flags, e.g. a small budget:
#     make run ARGS="--total-timesteps 30000 --num-skills 2"
# RUNS is the folder that holds the run folders; VENV the virtual environment.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
RUNS ?= runs
ARGS ?=

.PHONY: run test notebooks clean

$(VENV)/.installed: requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	touch $@

$(VENV)/.notebooks: $(VENV)/.installed requirements-notebooks.txt
	$(PY) -m pip install --quiet -r requirements-notebooks.txt
	touch $@

$(VENV)/.ray: $(VENV)/.installed requirements-ray.txt
	$(PY) -m pip install --quiet -r requirements-ray.txt
	touch $@

# The end of `make run`: where the run is, what SC and MI say, and the navigation study's ReST on DoorMaze beside it.
define SUMMARY
import json, sys
run = sys.argv[1]
result = json.load(open(run + "/eval.json"))
study = json.load(open("results/navigation.json"))
rest = study["aggregates"]["DoorMaze"]["rest"]
sc, mi = result["state_coverage"], result["mutual_information"]
low, high = rest["state_coverage"]["ci95"]
print(f"\nresults in {run}/: eval.json (SC, MI), skills.png (every skill's rollouts), TensorBoard logs "
      f"(tensorboard --logdir {run})")
print(f"SC {sc:.2f}: the skills visit {sc:.0%} of the maze's reachable 10 x 10 cells; MI {mi:.2f} nats "
      f"(at most log N: 2.30 for the default 10 skills): how well a visited cell tells which skill visited it.")
print(f"The navigation study's ReST on DoorMaze at {study['total_timesteps']:,} env steps, {len(study['seeds'])} "
      f"seeds: SC {rest['state_coverage']['mean']:.2f} [{low:.2f}, {high:.2f}], "
      f"MI {rest['mutual_information']['mean']:.2f} (docs/results.md).")
endef
export SUMMARY

run: $(VENV)/.installed
	@n=1; while [ -e "$(RUNS)/make-run-$$n" ]; do n=$$((n + 1)); done; \
	echo "$(PY) rest.py --env-id DoorMaze-v0 --runs-dir $(RUNS) --run-name make-run-$$n $(ARGS)"; \
	$(PY) rest.py --env-id DoorMaze-v0 --runs-dir "$(RUNS)" --run-name make-run-$$n $(ARGS) && \
	$(PY) -c "$$SUMMARY" "$(RUNS)/make-run-$$n"

test: $(VENV)/.notebooks $(VENV)/.ray
	$(PY) -m pytest -q -n auto --dist loadfile tests

notebooks: $(VENV)/.notebooks
	cd notebooks && ../$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --allow-root

clean:
	rm -rf $(VENV) $(RUNS)
