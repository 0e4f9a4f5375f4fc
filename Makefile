# singval — the two entry points a newcomer needs: `make demo` and `make test`.
# Both create (or refresh, when pyproject.toml changed) the local virtual
# environment .venv before running.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
EXTRAS ?= dev,notebooks,dask,icp,docs,view,gpl-solvers,fast

.PHONY: venv demo test lint notebooks docs bench clean chromium

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $(STAMP)

venv: $(STAMP)

demo: $(STAMP)
	@$(BIN)/singval run configs/bar_arap_bcd.yaml --out demo-output --force; rc=$$?; \
	if [ -d demo-output ]; then echo "demo outputs in $(CURDIR)/demo-output: result.json, mesh.vtu," \
	  "convergence.png, distortion_hist.png, render.png, run.log"; fi; exit $$rc

test: $(STAMP) chromium
	$(BIN)/python -m pytest -q

# The browser tests (tests/view) drive Debian's Chromium; install it when missing and we are root (CI).
chromium:
	@command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1 || \
	if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing chromium (apt-get) for the browser tests"; \
	  (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium) >/dev/null 2>&1 || \
	  echo "chromium could not be installed: the browser tests will be skipped"; \
	else echo "no chromium and not root: the browser tests will be skipped (apt-get install chromium)"; fi

# ruff (rules in pyproject.toml) and mypy (strict on the numerics packages, pyproject.toml [tool.mypy]);
# both run, the target fails if either reports anything.
lint: $(STAMP)
	@rc=0; $(BIN)/ruff check singval tests benchmarks || rc=1; $(BIN)/mypy singval || rc=1; exit $$rc

# Execute every notebook top to bottom (nbmake); a failing cell fails the target.
notebooks: $(STAMP)
	$(BIN)/python -m pytest --nbmake --nbmake-timeout=180 notebooks -q --durations=0

# The documentation site (MkDocs + mkdocstrings) into site/; any warning fails the build.
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir site

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_core.py

clean:
	rm -rf $(VENV) .pytest_cache site
