# The two commands of the README (./make.sh runs them where make is not installed yet).
#   make run    installs, builds and runs the main job
#   make test   installs, builds and passes every test
# CMAKE_FLAGS may come from the environment too (.ci/run sets -DOTOC_WERROR=ON so).
BUILD ?= build
JOBS  ?= $(shell nproc)
# Three tests per two cores: the long tests mostly wait (leases, time limits, a browser,
# a server's answer); at two per two cores the suite used 0.8 of the two. The one test
# that times itself (e2e_dashboard) runs alone (RUN_SERIAL).
TEST_JOBS ?= $(shell echo $$(( ($(JOBS) * 3 + 1) / 2 )))
CMAKE_FLAGS ?=
# Debian's interpreter, with Debian's NumPy, pandas and pybind11 (not a pyenv python3 on PATH).
PYTHON ?= /usr/bin/python3

.PHONY: run test tests build setup setup-test setup-python reproduce bench python clean

setup:
	scripts/setup.sh

setup-test:
	scripts/setup.sh --test

setup-python:
	scripts/setup.sh --python

# The two executables only: the test suites are built by `make test`.
build: setup
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS) --target otoc otoc-server

# The service with its embedded SQLite store in ./data and the dashboard at /.
run: build
	exec $(BUILD)/bin/otoc-server --data-dir data --static-dir static

# The paper's six presets against its published numbers.
reproduce: build
	$(BUILD)/bin/otoc reproduce

bench: build
	$(BUILD)/bin/otoc bench

# Everything `make test` runs, built (CI builds it as a stage of its own).
tests: setup-test
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)

test: tests
	cd $(BUILD) && ctest --output-on-failure -j $(TEST_JOBS)

# The Python package: the extension built by this tree's CMake (on the objects the
# executables use), the wheel from it by the package's backend (python -m build) into
# $(BUILD)/python/dist, installed into .venv, which sees Debian's packages.
python: setup-python
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS) --target otoc_python
	OTOC_EXTENSION="$$(realpath $(BUILD)/python/_otoc*.so)" $(PYTHON) -m build --no-isolation --wheel \
	  --outdir $(BUILD)/python/dist python
	$(PYTHON) -m venv --system-site-packages .venv
	.venv/bin/python -m pip install --no-index --force-reinstall --no-deps --quiet \
	  $(BUILD)/python/dist/otoc-*.whl
	@echo "otoc for Python: .venv/bin/python -c 'import otoc' (or: . .venv/bin/activate)"

clean:
	rm -rf $(BUILD)
