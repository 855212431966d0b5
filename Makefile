# ocpkit: the two commands a fresh machine needs are `make demo` and `make test`.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: demo test docs paper bench bench-full peers venv clean

# The example plugin is a real, separately packaged distribution: the tests discover it through
# its entry points (tests/test_plugins.py), exactly as a user's install would.  The deliberately
# broken one (examples/plugin-broken) is never installed here -- every `ocp` command would warn
# about it -- tests/test_plugins.py pip-installs it into build/test-plugins/ for its own use.
PLUGINS := examples/plugin-example

$(STAMP): pyproject.toml $(addsuffix /pyproject.toml,$(PLUGINS))
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev,docs]'
	$(PY) -m pip install -q $(addprefix -e ,$(PLUGINS))
	$(PY) -m pip uninstall -y -q ocpkit-plugin-broken 2>/dev/null || true   # from an older Makefile
	touch $(STAMP)

venv: $(STAMP)

# The paper's case (LG, 30 nodes, IPOPT) and the same problem refined, verified, side by side
# (ocp/demo.py); figures in out/paper/ and out/refined/, summaries in out/demo.json.
demo: $(STAMP)
	$(VENV)/bin/ocp demo --out out

test: $(STAMP)
	$(PY) -m pytest -q

paper: $(STAMP)
	PYTHONPATH=. $(PY) benchmarks/paper_reproduction.py

# The documentation site, warnings as errors (tests/test_docs.py runs the same build).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir build/site

bench: $(STAMP)
	$(VENV)/bin/ocp bench --profile quick --out bench-out --force

bench-full: $(STAMP)
	$(VENV)/bin/ocp bench --profile full --jobs 2 --out bench-out/full --force

# Side-by-side comparison with rockit, pycollo and Dymos: the optional [peers] extra goes into a
# venv of its own (its dependency pins would move the main venv's), long: about 3 hours.
PEERS_VENV := .venv-peers
$(PEERS_VENV)/.installed: pyproject.toml
	test -x $(PEERS_VENV)/bin/python || $(PYTHON) -m venv $(PEERS_VENV)
	$(PEERS_VENV)/bin/python -m pip install -q -e '.[dev,peers]'
	touch $@

peers: $(PEERS_VENV)/.installed
	nice $(PEERS_VENV)/bin/python benchmarks/peers/run.py --out bench-out/peers

clean:
	rm -rf $(VENV) $(PEERS_VENV) out build bench-out *.egg-info
