# Two commands do everything on a fresh machine: `make demo` and `make test`.
VENV    := .venv
PYTHON  := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
# The tests run on every core, one test file per worker (module fixtures are built once).
PYTEST_ARGS ?= -n auto --dist loadfile

# Headless robosuite and MuJoCo: no X server, no keyboard device.
export PYNPUT_BACKEND := dummy
export MUJOCO_GL := egl
export PYOPENGL_PLATFORM := egl
export HF_HUB_OFFLINE := 1
export TOKENIZERS_PARALLELISM := false

.PHONY: install demo test lint format clean

install: $(STAMP)

# Re-installs only when the dependency pins or the package metadata change.
$(STAMP): pyproject.toml constraints.txt
	test -x $(PYTHON) || python3 -m venv $(VENV)
	$(PYTHON) -m pip install --quiet --upgrade "pip>=24"
	$(PYTHON) -m pip install --quiet --constraint constraints.txt --editable ".[dev,gamepad]"
	touch $(STAMP)

demo: install
	$(VENV)/bin/lerobot-latent-demo --output_dir=outputs/demo

test: install
	$(PYTHON) -m pytest $(PYTEST_ARGS)

lint: install
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

format: install
	$(VENV)/bin/ruff check --fix .
	$(VENV)/bin/ruff format .

clean:
	rm -rf outputs .pytest_cache .ruff_cache
