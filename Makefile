# The two commands: `make run` (set up and run the mini pipeline) and `make test`.
PYTHON ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test test-warp install repro clean-venv

run: install
	$(BIN)/python -m pdc.tools.dvc_setup
	PATH="$(CURDIR)/$(BIN):$$PATH" MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/dvc repro

test: install
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q -rsx -n 2 --dist loadfile

# The MuJoCo Warp backend's tests (optional extra; the first run compiles Warp's kernels, ~2 min)
test-warp: install
	$(BIN)/python -m pip install -q -e ".[warp,test]"
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -q tests/test_warp_backend.py

install: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV) || python3 -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	# torch first, pinned: this picks the CPU build on disk instead of a CUDA download
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e ".[test]"
	touch $(STAMP)

clean-venv:
	rm -rf $(VENV)
