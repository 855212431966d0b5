# ocpkit: the two commands a fresh machine needs are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test venv clean paper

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

paper: $(STAMP)
	PYTHONPATH=. $(PY) benchmarks/paper_reproduction.py

clean:
	rm -rf $(VENV) out build *.egg-info
