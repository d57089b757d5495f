# Everything a fresh machine needs: `make test` and `make demo` create the virtual environment themselves.
# System package needed by open3d: libusb-1.0-0 (Debian/Ubuntu: apt-get install libusb-1.0-0).
PYTHON ?= python3.11
VENV ?= .venv
BIN := $(VENV)/bin
WORKERS ?= 2

.PHONY: install test test-fast lint demo embedded realhand clean

$(VENV)/.installed: pyproject.toml setup.py constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[dev,cluster]'
	@$(BIN)/python -c "import open3d" 2>/dev/null || echo "warning: open3d cannot be imported; install the system package libusb-1.0-0"
	touch $@

install: $(VENV)/.installed

lint: install
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest -n $(WORKERS) --dist loadgroup -q

# The inner loop: everything but the tests marked slow (whole-pipeline runs, real-hand simulations, the wheel,
# kill -9) and those that need GMPP_ASSETS; under 2 minutes on 2 cores.
test-fast: install
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -n $(WORKERS) --dist loadgroup -q -m "not slow and not assets"

demo: install
	$(BIN)/gmpp demo --out demo-out --workers $(WORKERS)

# Regenerate the shipped grasps of the embedded default (gmpp_data/embedded_data) from their recipe (about 205 CPU min, about 10 min per hand with 2 workers).
embedded: install
	$(BIN)/gmpp rebuild embedded --workers $(WORKERS)

# Regenerate gmpp's own real-hand MultiDex (gmpp_data/realhand_data) from its recipe; needs the GenDexGrasp data folder.
realhand: install
	$(BIN)/gmpp rebuild realhand --assets $(GMPP_ASSETS) --workers $(WORKERS)

clean:
	rm -rf $(VENV) demo-out .pytest_cache
