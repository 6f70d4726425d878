# vsa2gen: `make generate` writes generated/, `make test` runs the test suite.
# Both bootstrap .venv with the pinned requirements on first use.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.vsa2gen-installed

.PHONY: all generate check-generated test clean
all: generate

$(STAMP): requirements.txt pyproject.toml vsa2gen/__init__.py
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps --no-build-isolation -e .
	touch $@

generate: $(STAMP)
	$(PY) -m vsa2gen generate

check-generated: $(STAMP)
	$(PY) -m vsa2gen generate --check

test: $(STAMP)
	$(PY) -m pytest -q

clean:
	rm -rf build results

# Feature areas add their targets (figures, bench, firmware, check-c, ...) in mk/*.mk.
-include $(sort $(wildcard mk/*.mk))
