# vsa2gen: `make generate` writes generated/, `make test` runs the test suite.
# Both bootstrap .venv with the pinned requirements on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.vsa2gen-installed

.PHONY: all help generate check-generated test clean
all: generate ## the default: generate

# Every target with a "## what it does" comment on its rule line (Makefile and mk/*.mk).
help: ## list every target with one line each
	@grep -hE '^[a-zA-Z0-9_-]+:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([^:]+):.*## (.*)/\1\t\2/' | \
	  awk -F'\t' '{ printf "  %-18s %s\n", $$1, $$2 }'

$(STAMP): requirements.txt pyproject.toml vsa2gen/__init__.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $@

generate: $(STAMP) ## derive, emit and write generated/*.{h,c} (bootstraps .venv on first use)
	$(PY) -m vsa2gen generate

check-generated: $(STAMP) ## diff generated/ against a fresh render; writes nothing
	$(PY) -m vsa2gen generate --check

# One pytest-xdist worker per core; a test file stays on one worker (its module fixtures run once).
TEST_JOBS ?= $(shell nproc 2>/dev/null || echo 2)
test: $(STAMP) ## the whole test suite (pytest on TEST_JOBS workers); .ci/run calls this
	$(PY) -m pytest -q -n $(TEST_JOBS) --dist loadfile

clean: ## remove build/ and results/
	rm -rf build results

# Feature areas add their targets (figures, bench, firmware, check-c, ...) in mk/*.mk.
-include $(sort $(wildcard mk/*.mk))
