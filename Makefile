# Two commands on a fresh Debian machine with Python 3.11 (README):
#   make demo   - create .venv, install the toolkit, run the main job (ctem demo)
#   make test   - create .venv if needed, install the test extras (napari, PyQt6,
#                 pytest-xvfb, pytest-xdist, ...), install the Debian packages headless
#                 napari needs (when missing and we are root), run the test suite on
#                 2 workers (the CI machine has 2 cores).
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
DEMO_OUT ?= demo-out
# Debian packages that napari/Qt need to draw under a virtual X server.
XVFB_DEBS := xvfb libxcb-icccm4 libxcb-keysyms1 libxcb-xinerama0 libxcb-cursor0 libxkbcommon-x11-0 libgl1 libegl1 libfontconfig1 libdbus-1-3

.PHONY: demo test install install-test system-deps clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.core-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.test-installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[napari,distributed,test]'
	touch $@ $(VENV)/.core-installed

install: $(VENV)/.core-installed

install-test: $(VENV)/.test-installed

system-deps:
	@missing=""; for p in $(XVFB_DEBS); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "Installing Debian packages for headless napari:$$missing"; \
	    DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing >/dev/null; \
	  else echo "WARNING: missing Debian packages (need root to install):$$missing"; fi; \
	fi

demo: $(VENV)/.core-installed
	$(BIN)/ctem demo --out $(DEMO_OUT) --overwrite

test: $(VENV)/.test-installed system-deps
	$(BIN)/python -m pytest -n 2

clean:
	rm -rf $(VENV) $(DEMO_OUT) .pytest_cache
