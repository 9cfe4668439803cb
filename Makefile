# Three entry points: `make run` (the main job), `make test` (the whole suite) and `make notebooks`
# (JupyterLab on the classroom notebooks). Each creates .venv from the pinned requirements on first use;
# `make test` and `make notebooks` add the notebooks' extra (requirements-notebooks.txt: JupyterLab);
# `make test` also adds the cluster extra (requirements-ray.txt: Ray, for the studies' --ray-address), and runs
# the suite on every core (pytest-xdist: one test file per worker, so a file's shared fixtures are built once).
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python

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

run: $(VENV)/.installed
	$(PY) rest.py --env-id DoorMaze-v0

test: $(VENV)/.notebooks $(VENV)/.ray
	$(PY) -m pytest -q -n auto --dist loadfile tests

notebooks: $(VENV)/.notebooks
	cd notebooks && ../$(VENV)/bin/jupyter lab --ServerApp.ip=127.0.0.1 --allow-root

clean:
	rm -rf $(VENV) runs
