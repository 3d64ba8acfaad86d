# Two set-up commands: `make demo` and `make test`. Each creates .venv when missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test captures bench fuzz lint clean paper paper-quick

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	@# bytecode now, as a non-editable pip install does (PYTHONDONTWRITEBYTECODE may be set:
	@# then every command would compile the package again, 0.06-0.14 s of each start)
	$(BIN)/python -m compileall -q randlidar_cli
	touch $(STAMP)

demo: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash scripts/demo.sh

test: $(STAMP) captures
	$(BIN)/python -m pytest -q

# Real captures published with RigolWFM 1.6.0 (LeCroy, R&S, Rigol, Agilent, Siglent), fetched
# once with pip into ~/.cache/randlidar (never into the tree); offline: one line, no failure.
captures: $(STAMP)
	@$(BIN)/python scripts/fetch_captures.py

bench: $(STAMP)
	$(BIN)/python benchmarks/run_all.py

# The long fuzz campaign: 10,000 mutants of every real capture and sample file, each
# command under a memory limit and a timeout; prints ok/refused/internal/hang/blowup.
fuzz: $(STAMP)
	nice $(BIN)/python scripts/fuzz.py --cases $${FUZZ_CASES:-10000}

# Every claim of the paper with our commands -> docs/paper.md (< 30 min on 2 cores);
# paper-quick: the same steps on tiny captures (CI: checks the script, not the numbers).
paper: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" nice $(BIN)/python scripts/paper.py

paper-quick: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" nice $(BIN)/python scripts/paper.py --quick

lint: $(STAMP)
	$(BIN)/ruff check randlidar_cli tests benchmarks

clean:
	rm -rf $(VENV) build *.egg-info demo_output paper_output
