# The two commands of the README (./make.sh runs them where make is not installed yet).
#   make run    installs, builds and runs the main job
#   make test   installs, builds and passes every test
# CMAKE_FLAGS may come from the environment too (.ci/run sets -DOTOC_WERROR=ON so).
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: run test tests build setup setup-test reproduce bench clean

setup:
	scripts/setup.sh

setup-test:
	scripts/setup.sh --test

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
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

clean:
	rm -rf $(BUILD)
