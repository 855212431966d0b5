# ocpkit: the two commands a fresh machine needs are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test venv clean bench bench-full peers

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/ocp solve quadrotor --transcription lg --nodes 30 --solver ipopt --plot out --json out/quadrotor.json

test: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	$(VENV)/bin/ocp bench --profile quick --out bench-out

bench-full: $(STAMP)
	$(VENV)/bin/ocp bench --profile full --jobs 2 --out bench-out/full

# Side-by-side comparison with rockit, pycollo and Dymos (installs the optional [peers] extra).
peers: $(STAMP)
	$(PY) -m pip install -q -e '.[peers]'
	$(PY) benchmarks/peers/run.py --out bench-out/peers

clean:
	rm -rf $(VENV) out build bench-out *.egg-info
