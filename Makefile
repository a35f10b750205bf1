# The two commands of the README.
#   make run    installs, builds and runs the main job
#   make test   installs, builds and passes every test
BUILD ?= build
JOBS  ?= $(shell nproc)
CMAKE_FLAGS ?=

.PHONY: run test build setup setup-test reproduce bench clean

setup:
	scripts/setup.sh

setup-test:
	scripts/setup.sh --test

build: setup
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)

# The service with its embedded SQLite store in ./data and the dashboard at /.
run: build
	exec $(BUILD)/bin/otoc-server --data-dir data --static-dir static

# The paper's six presets against its published numbers.
reproduce: build
	$(BUILD)/bin/otoc reproduce

bench: build
	$(BUILD)/bin/otoc bench

test: setup-test
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release $(CMAKE_FLAGS)
	cmake --build $(BUILD) -j $(JOBS)
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

clean:
	rm -rf $(BUILD)
