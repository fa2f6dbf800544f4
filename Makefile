# The two commands of the README: `make demo` and `make test`.
VENV ?= .venv
CORES ?= all

.PHONY: setup demo test lint mutation clean

setup:
	bash tools/setup.sh

# Build the demo campaign and run every stage on it.
demo: setup
	$(VENV)/bin/snakemake --cores $(CORES)

# Unit tests of the library and workflow tests (dry run, a small real run, lint).
test: setup
	$(VENV)/bin/python -m pytest

# Mutation score of the geometry core per module (slow; MODULES="gcp survey" for some).
mutation: setup
	$(VENV)/bin/python -m pip install --quiet "$$(grep -o 'mutmut==[0-9.]*' pyproject.toml)"
	$(VENV)/bin/python benchmarks/mutation.py $(MODULES)

lint: setup
	$(VENV)/bin/snakefmt --check Snakefile workflow/rules
	$(VENV)/bin/snakemake --lint
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf results logs .snakemake
