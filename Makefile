# lerobot-telecatch: every target sets itself up on a fresh machine (venv + editable install).
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.telecatch-installed
export HF_HUB_OFFLINE ?= 1
export MUJOCO_GL ?= egl

.PHONY: install demo env-demo paper test test-slow bench clean

$(STAMP): pyproject.toml env_plugin/pyproject.toml
	@test -x $(PY) || $$(scripts/find-python312) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	@# a stale *.egg-info left in the tree by a non-editable build would shadow the installed metadata
	@# (entry points) for any Python started here
	rm -rf lerobot_telecatch.egg-info env_plugin/lerobot_env_telecatch.egg-info
	$(PY) -m pip install -q -e ./env_plugin -e ".[test]"
	@touch $@

install: $(STAMP)

# The main job on its embedded defaults (shipped expert, local datasets/checkpoints, no Hub account):
# collect -> lerobot-train DP-U3R -> Table 2 -> Tele-Pure vs Tele-Catch -> videos -> report.md.
# Resumable: re-running skips finished stages.
demo: install
	$(VENV)/bin/telecatch pipeline --preset=demo --out outputs/pipeline/demo

# A one-minute look at the env alone: the shipped expert vs a still hand, video + summary.
env-demo: install
	$(VENV)/bin/telecatch demo --out outputs/demo

# The full-scale run of configs/pipeline/paper.json (hours; trains on a GPU when one is present).
paper: install
	$(VENV)/bin/telecatch pipeline --preset=paper --out outputs/pipeline/paper

# The test suite CI runs (heavy runs are marked `slow` and skipped here).
test: install
	$(PY) -m pytest -m "not slow" -q

test-slow: install
	$(PY) -m pytest -m slow -q

# Every bench/ script; rewrites BENCHMARKS.md's generated block (e.g. BENCH_ARGS="--only daim --quick").
bench: install
	$(PY) bench/run_all.py $(BENCH_ARGS)

clean:
	rm -rf outputs .pytest_cache build dist env_plugin/build env_plugin/dist \
		lerobot_telecatch.egg-info env_plugin/lerobot_env_telecatch.egg-info
