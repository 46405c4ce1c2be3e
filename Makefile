# Two commands for everything: `make reproduce` (set-up + the paper's simulation) and `make test`.
#
# The first run creates .venv and installs the project (CPU torch first). Variables:
#   TORCH_INDEX_URL  pip index for torch. Empty (default): plain `pip install torch==...`, which
#                    here finds a local CPU wheel; on an ordinary Linux machine that line pulls the
#                    multi-GB CUDA build, so use TORCH_INDEX_URL=https://download.pytorch.org/whl/cpu
#   OUT              where `make reproduce` writes (default runs/reproduce; OUT=results rewrites
#                    the committed results)
#   PYTHON           the interpreter that creates the venv (default python3)

PYTHON ?= python3
VENV ?= .venv
TORCH_VERSION ?= 2.13.0
TORCH_INDEX_URL ?=
OUT ?= runs/reproduce
EXTRAS ?= rl,render,dev,distributed,zoo,panda

BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
TORCH_INDEX := $(if $(TORCH_INDEX_URL),--index-url $(TORCH_INDEX_URL),)

.PHONY: reproduce test lint venv clean-venv

reproduce: $(STAMP)
	$(BIN)/forcetrack reproduce --out $(OUT)

test: $(STAMP) lint
	$(BIN)/python -m forcetrack.train.report --check
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

venv: $(STAMP)

# Re-installed when pyproject.toml changes.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet $(TORCH_INDEX) torch==$(TORCH_VERSION)
	$(BIN)/python -m pip install --quiet -e ".[$(EXTRAS)]"
	touch $(STAMP)

clean-venv:
	rm -rf $(VENV)
