# lerobot-telecatch: every target sets itself up on a fresh machine (venv + editable install).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.telecatch-installed
export HF_HUB_OFFLINE ?= 1
export MUJOCO_GL ?= egl

.PHONY: install demo test test-slow bench clean

$(STAMP): pyproject.toml env_plugin/pyproject.toml
	@test -x $(PY) || $$(scripts/find-python312) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ./env_plugin -e ".[test]"
	@touch $@

install: $(STAMP)

# The main job on its embedded defaults (shipped expert, local datasets/checkpoints, no Hub account).
demo: install
	$(VENV)/bin/telecatch demo --out outputs/demo

# The test suite CI runs (heavy runs are marked `slow` and skipped here).
test: install
	$(PY) -m pytest -m "not slow" -q

test-slow: install
	$(PY) -m pytest -m slow -q

bench: install
	$(PY) bench/run_all.py

clean:
	rm -rf outputs .pytest_cache
