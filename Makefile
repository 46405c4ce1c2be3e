# Two commands for everything: `make reproduce` (set-up + the paper's simulation) and `make test`
# (ruff, `make docs`: the generated tables' check and the site's strict build, then the tests).
#
# The first run creates .venv and installs the project (CPU torch first). Variables:
#   TORCH_INDEX_URL  pip index for torch. Empty (default): plain `pip install torch==...`, which on
#                    an ordinary Linux machine pulls the multi-GB CUDA build; for CPU torch use
#                    TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
#   OUT              where `make reproduce` writes (default runs/reproduce; OUT=results rewrites
#                    the committed results)
#   PYTHON           the interpreter that creates the venv (default python3)
#   EXTRAS           the project's extras installed (the README's by-hand line names the same)

PYTHON ?= python3
VENV ?= .venv
TORCH_VERSION ?= 2.13.0
TORCH_INDEX_URL ?=
OUT ?= runs/reproduce
EXTRAS ?= rl,render,dev,distributed,zoo,docs,panda

BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_INDEX := $(if $(TORCH_INDEX_URL),--index-url $(TORCH_INDEX_URL),)

.PHONY: reproduce test lint docs venv clean-venv

reproduce: $(STAMP)
	$(BIN)/forcetrack reproduce --out $(OUT)

test: $(STAMP) lint docs
	$(BIN)/python -m pytest -q

# The generated tables must match results/, then the site must build without a warning (site/).
docs: $(STAMP)
	$(BIN)/python -m forcetrack.train.report --check
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --quiet --site-dir site

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

venv: $(STAMP)

# Re-installed when pyproject.toml changes.
# pip's own progress shows; the whole install takes 3-5 minutes (torch and the extras' downloads).
$(STAMP): pyproject.toml
	@echo "make: installing forcetrack into $(VENV) with torch and the extras $(EXTRAS): about 3-5 min"
	$(PYTHON) -m venv $(VENV)
	@date +%s > $(VENV)/.install-start
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --progress-bar on $(TORCH_INDEX) torch==$(TORCH_VERSION)
	$(BIN)/python -m pip install --progress-bar on -e ".[$(EXTRAS)]"
	@echo "make: installed in $$(( $$(date +%s) - $$(cat $(VENV)/.install-start) )) s"
	touch $(STAMP)

clean-venv:
	rm -rf $(VENV)
