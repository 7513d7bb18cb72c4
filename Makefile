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
	$(PY) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e ".[test]"
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/supervisory reproduce lorenz --out out/lorenz

test: $(STAMP)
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
