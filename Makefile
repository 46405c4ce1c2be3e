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

.PHONY: reproduce test lint docs venv clean-venv study-v3

reproduce: $(STAMP)
	$(BIN)/forcetrack reproduce --out $(OUT)

# Study v3 (docs/study-v3.md): ten training runs into runs/study_v3 (a finished run is kept),
# selection on validation, then test_v3 and test_v2 scored into results/residual_study_v3 and the
# released agent into results/residual_dynamic; about an hour on 2 idle cores.
STUDY_V3_TRAIN := --base robust-dynamic --distribution v3 --timesteps 600000 --eval-freq 50000 \
	--checkpoint-freq 100000 --no-progress-bar
study-v3: $(STAMP)
	for k in 0 1 2 3 4; do \
	  for variant in no-memory window4; do \
	    out=runs/study_v3/$$variant/seed_$$k; \
	    window=$$( [ $$variant = window4 ] && echo "--error-window 4" ); \
	    [ -f $$out/train_summary.json ] || \
	      $(BIN)/forcetrack train $(STUDY_V3_TRAIN) --seed $$k $$window --out $$out || exit 1; \
	  done; \
	done
	$(BIN)/python -m forcetrack.train.study.v3 select --runs runs/study_v3
	$(BIN)/python -m forcetrack.train.study.v3 score
	$(BIN)/forcetrack report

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
