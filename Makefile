# The project's commands. `make test` is what CI runs; every target first installs what is missing.
BUILD      ?= build
BUILD_ASAN ?= build-asan
BUILD_TSAN ?= build-tsan
JOBS       ?= $(shell nproc)
TEST_VENV  := $(BUILD)/test-venv
CMAKE_GEN  := -G Ninja

.PHONY: all deps configure build test test-unit test-asan test-tsan test-package deb regress regress-update bench demo eval install format clean

all: build

deps:
	@scripts/install-deps

$(BUILD)/build.ninja: deps CMakeLists.txt
	cmake -S . -B $(BUILD) $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=RelWithDebInfo -DMAGHEAD_WERROR=ON \
	    -DMAGHEAD_PYTHON=$(abspath $(TEST_VENV))/bin/python

configure: $(BUILD)/build.ninja

build: deps configure
	cmake --build $(BUILD) -j $(JOBS)

# The sanitizer build: clang, ASan + UBSan, core, unit tests and fuzz targets only. -O1 as the
# sanitizers advise: unoptimised Eigen would make the tests crawl; assertions stay on.
$(BUILD_ASAN)/build.ninja: deps CMakeLists.txt
	CC=clang CXX=clang++ cmake -S . -B $(BUILD_ASAN) $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=Debug \
	    -DCMAKE_C_FLAGS_DEBUG="-O1 -g" -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
	    -DMAGHEAD_WERROR=ON -DMAGHEAD_SANITIZE=ON

test-asan: deps $(BUILD_ASAN)/build.ninja
	cmake --build $(BUILD_ASAN) -j $(JOBS)
	ctest --test-dir $(BUILD_ASAN) -L unit --output-on-failure -j $(JOBS)

# The thread sanitizer build: clang, TSan, the daemon's tests only (its unit tests and magheadd as
# a process beside the simulator). Only the test targets are built. setarch -R: a kernel with
# more mmap randomisation than this TSan knows would otherwise refuse to start it.
$(BUILD_TSAN)/build.ninja: deps CMakeLists.txt
	CC=clang CXX=clang++ cmake -S . -B $(BUILD_TSAN) $(CMAKE_GEN) -DCMAKE_BUILD_TYPE=Debug \
	    -DCMAKE_C_FLAGS_DEBUG="-O1 -g" -DCMAKE_CXX_FLAGS_DEBUG="-O1 -g" \
	    -DMAGHEAD_WERROR=ON -DMAGHEAD_TSAN=ON

# One test at a time: each runs a sanitized magheadd beside an emulator at up to ten times real
# time, and two of them on two cores starve each other (the calibration chain test failed so).
test-tsan: deps $(BUILD_TSAN)/build.ninja
	cmake --build $(BUILD_TSAN) -j $(JOBS) --target test_daemon_parts test_magheadd
	TSAN_OPTIONS="halt_on_error=1 second_deadlock_stack=1 suppressions=$(abspath test/tsan.supp)" setarch $$(uname -m) -R \
	    ctest --test-dir $(BUILD_TSAN) --output-on-failure -j 1

test-unit: build
	ctest --test-dir $(BUILD) -L unit --output-on-failure -j $(JOBS)

# LCM's Python binding for the Python example's test (PyPI; Debian has none). Offline, the
# test is left out with a warning and the rest runs.
$(TEST_VENV)/.made: test/python-requirements.txt | deps
	@mkdir -p $(BUILD)
	@(python3 -m venv $(TEST_VENV) && $(TEST_VENV)/bin/pip install -q -r test/python-requirements.txt) || \
	    echo "make: WARNING: could not install test/python-requirements.txt; the Python example's test is off"
	@touch $@

test: $(TEST_VENV)/.made build
	cmake -S . -B $(BUILD) > /dev/null  # sees the test venv made after the first configure
	cmake --build $(BUILD) -j $(JOBS)
	ctest --test-dir $(BUILD) --output-on-failure -j $(JOBS)
	$(MAKE) --no-print-directory test-asan
	$(MAKE) --no-print-directory test-tsan

# The regression suite (README.md, "Regression suite"): every case of test/regress/cases against
# its expected files, a diff for each difference. `make test` runs it too (label regress).
regress: build
	ctest --test-dir $(BUILD) -L regress --output-on-failure -j $(JOBS)

# Rewrites the expected files from this build: read the diff, and say why in the commit.
regress-update: build
	$(BUILD)/bin/maghead-regress --update

# Benchmarks print figures; they are not tests and never fail on speed.
bench: build
	@for bench in $(BUILD)/bin/bench_*; do [ -x "$$bench" ] || continue; echo "== $$bench"; "$$bench" || exit 1; done

# The README's first command: an emulated MTi on a pty, magheadd on it, heading against truth.
demo: build
	@tools/demo/run $(BUILD)

# Accuracy against VQF and x-io Fusion on BROAD and simulated drives (a venv in the build tree;
# needs PyPI). Not part of `make test`.
eval: build
	tools/eval/run $(BUILD)

install: build
	cmake --install $(BUILD)

# The Debian packages, from the tested build: $(BUILD)/deb/magheadd_<version>_<arch>.deb and
# python3-magheadd-lcmtypes_<version>_all.deb (scripts/build-deb).
deb: build
	scripts/build-deb $(BUILD) $(BUILD)/deb

# Installs them into a fresh Debian 12 made by debootstrap (cached in $(BUILD)/package-test),
# runs them there and purges them (test/package/run). Needs root and Debian's mirror, else it
# says SKIP; CI runs it after `make test` with MAGHEAD_PACKAGE_TEST_REQUIRED=1.
test-package: deb
	test/package/run $(BUILD)

format: deps
	git ls-files '*.cpp' '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD) $(BUILD_ASAN) $(BUILD_TSAN)
