PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
MUTATION_STAMP := $(VENV)/.installed-mutation
# `make mutation MUTANTS='supervisory.core.partition.*'` re-runs only these mutants (mutmut names or globs)
MUTANTS ?=
MUTATION_JOBS ?= 2

.PHONY: demo test install bench clean mutation mutation-clean

$(BIN)/python:
	@echo "==> creating the virtual environment $(VENV)"
	$(PY) -m venv $(VENV)

# tools/heartbeat.py prints "... still installing (N s)" while pip is silent (issue 18: a line at least every 5 s)
$(STAMP): $(BIN)/python pyproject.toml
	@echo "==> installing supervisory and its dependencies into $(VENV) (first time: a few minutes)"
	@$(BIN)/python tools/heartbeat.py upgrading pip -- $(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python tools/heartbeat.py installing -- $(BIN)/python -m pip install --progress-bar off -e ".[test]"
	@# byte-compiled as a regular (non-editable) install is: a new process then imports the package ~50 ms
	@# sooner, also where PYTHONDONTWRITEBYTECODE keeps Python from writing the .pyc files itself
	@$(BIN)/python -m compileall -q src > /dev/null
	@touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	@echo "==> the paper's Lorenz Tables 1-2 with figures into out/lorenz (the first numba run on a machine compiles the engine: ~15 s on 2 cores; the live line on stderr shows the stage)"
	$(BIN)/supervisory reproduce lorenz --out out/lorenz
	@echo "==> the same as one HTML file: out/lorenz/report.html (supervisory report, docs/report.md)"
	$(BIN)/supervisory report lorenz --out out/lorenz/report.html

test: $(STAMP)
	@echo "==> the test suite (the first run on a machine compiles the numba engine first)"
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/lorenz.py

# Mutation testing (not part of CI; docs/testing.md): mutmut over the modules of [tool.mutmut]
# in pyproject.toml.  Results are kept in mutants/ between runs (only changed functions are
# re-tested); `make mutation-clean` first for a full run from scratch.
$(MUTATION_STAMP): $(STAMP) pyproject.toml
	$(BIN)/python -m pip install -q -e ".[test,mutation]"
	touch $(MUTATION_STAMP)

mutation: $(MUTATION_STAMP)
	@mkdir -p out/mutation
	@start=$$(date +%s); \
	set -f; $(BIN)/mutmut run --max-children $(MUTATION_JOBS) $(MUTANTS) > out/mutation/run.log 2>&1; rc=$$?; \
	wall=$$(( $$(date +%s) - start )); \
	if [ $$rc -ne 0 ]; then tail -c 3000 out/mutation/run.log; echo "mutmut run failed ($$rc), log: out/mutation/run.log"; exit $$rc; fi; \
	if [ -n "$(MUTANTS)" ]; then tr '\r' '\n' < out/mutation/run.log | sed -n '/^Mutant results/,$$p'; fi; \
	$(BIN)/python tools/mutation_report.py --wall $$wall --json out/mutation/mutants.json > out/mutation/report.txt
	@sed -n '1,/^Mutants no test killed/p' out/mutation/report.txt
	@echo "full report: out/mutation/report.txt"

mutation-clean:
	rm -rf mutants out/mutation

clean:
	rm -rf out .pytest_cache
