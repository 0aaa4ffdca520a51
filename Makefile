# Every target sets up its own virtual environment from scratch on first use,
# so `make demo` and `make test` work on a machine with only Python 3.11 and make.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp
OUT    ?= results

.PHONY: demo test test-all lint bench readme starts constraints clean

# The dependencies at the versions of constraints.txt (the ones last checked); pyproject.toml
# holds the ranges a `pip install gaitforge` accepts.
$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -c constraints.txt -e '.[test]'
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/gaitforge reproduce --out $(OUT)

# The linters run first: `make test` (and so CI, through .ci/run) fails on a ruff or mypy finding.
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m mypy

test: lint
	$(PY) -m pytest

test-all: $(STAMP)
	$(PY) -m pytest -m ''

# Recompute both papers (full mode) and regenerate README's results table, the snapshot the test
# suite checks it against (tests/reproduce/readme_results/) and README's three figures.
readme: $(STAMP)
	$(VENV)/bin/gaitforge reproduce --out $(OUT)
	$(PY) -m gaitforge.reproduce.readme_table $(OUT) --write README.md --snapshot tests/reproduce/readme_results
	cp $(OUT)/khan_chen/khan_chen_figures23/khan_chen_fig3.png docs/img/khan_chen_fig3.png
	cp $(OUT)/hardt/hardt_sweep/hardt_fig3_energy.png docs/img/hardt_fig3_energy.png
	cp $(OUT)/hardt/hardt_gaits/hardt_walk_50-frame.png docs/img/hardt_walk-frame.png

# Rewrite the stored starts shipped for the built-in five-link biped (gaitforge.walking.library)
# and for the example model files on the general path (gaitforge.walking.general_starts)
# from their speed sweeps; needed after a change to the walking transcription's layout.
# Otherwise `python -m gaitforge.walking.start_parity [--seven-link]` re-solves only the points that differ, monotone.
starts: $(STAMP)
	$(PY) -m gaitforge.walking.library
	$(PY) -m gaitforge.walking.general_starts

bench: $(STAMP)
	$(PY) benchmarks/run.py

# Newest versions within pyproject.toml's ranges, in a scratch environment, written to
# constraints.txt: run `make test` (and `make readme` if numbers moved) before committing it.
constraints:
	rm -rf .venv-constraints
	$(PYTHON) -m venv .venv-constraints
	.venv-constraints/bin/python -m pip install --quiet --upgrade pip
	.venv-constraints/bin/python -m pip install --quiet -e '.[test]'
	{ sed -n '/^#/p' constraints.txt; .venv-constraints/bin/python -m pip freeze --exclude-editable | grep -v '^gaitforge'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt
	rm -rf .venv-constraints

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
