# Two commands on a fresh machine: `make demo` and `make test`. `make .venv` does the set-up alone.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
SCENARIO ?= fixed_gripper_trot

.PHONY: .venv demo test test-all soak lint format check-readme diagrams bench clean lcmtypes lcm-jar lcm-spy native native-dev test-asan

.venv: $(STAMP)

$(STAMP): pyproject.toml requirements.txt scripts/install-system-deps.sh
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/pip install -q -r requirements.txt
	$(MAKE) native
	./scripts/install-system-deps.sh
	@touch $(STAMP)

demo: $(STAMP)
	$(BIN)/alma run $(SCENARIO) --out out/$(SCENARIO)

# On 2 pytest-xdist workers (PYTEST_WORKERS=0: in this process); tests sharing an expensive
# fixture stay on one worker (tests/conftest.py).
PYTEST_WORKERS ?= 2
test: $(STAMP)
	$(BIN)/python -m pytest -q -n $(PYTEST_WORKERS) --dist loadgroup

# ruff (pyproject.toml [tool.ruff]): lint and format check, zero findings; `make format` rewrites.
# (ruff is pinned here, not in requirements.txt: adding it there would rebuild every .venv.)
RUFF_VERSION := 0.17.5
$(BIN)/ruff: $(STAMP)
	$(BIN)/pip install -q ruff==$(RUFF_VERSION)

lint: $(BIN)/ruff
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/python scripts/readme_layout.py --check

format: $(BIN)/ruff
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

# Includes the long (full-form) experiment runs.
test-all: $(STAMP)
	$(BIN)/python -m pytest -q --run-slow -n $(PYTEST_WORKERS) --dist loadgroup

# 10 minutes of simulated trotting on random commands and gait switches, gripper held
# (experiments/soak.py): no fall, no fallback, memory growth <= 5 MB, no slowdown; exit 1 if not.
soak: $(STAMP)
	$(BIN)/python -m experiments.soak --out out/soak

# Every measured figure of the README, rerun by its command (scripts/check_readme.py: every scenario
# and experiment in full; CHECK_README_ARGS=--slow adds the push-margin grid, =--print lists the
# measured values, =--update writes them into the README).
check-readme: $(STAMP)
	$(BIN)/python scripts/check_readme.py $(CHECK_README_ARGS)

diagrams: $(STAMP)
	$(BIN)/alma diagram --all --out diagrams

bench: $(STAMP)
	$(BIN)/alma bench sim

# LCM types: regenerate the committed Python from alma/station/lcm/lcmtypes/*.lcm (a test checks it).
lcmtypes: $(STAMP)
	$(BIN)/python -c "from alma.station.lcm.lcmtypes import generate; generate()"

# The types as Java classes for lcm-spy (needs a JDK): out/lcmtypes/alma_lcmt.jar.
LCM_JAR = $(shell $(BIN)/python -c "from alma.station.lcm.lcmtypes import lcm_jar; print(lcm_jar())" 2>/dev/null)
lcm-jar: $(STAMP)
	rm -rf out/lcmtypes
	$(BIN)/python -c "from alma.station.lcm.lcmtypes import generate; generate('out/lcmtypes/src', 'java')"
	javac -nowarn -cp $(LCM_JAR) -d out/lcmtypes/classes out/lcmtypes/src/alma_lcmt/*.java
	jar cf out/lcmtypes/alma_lcmt.jar -C out/lcmtypes/classes .

# lcm-spy decoding our traffic (LCM_URL defaults to LCM's, as alma's does).
LCM_URL ?= udpm://239.255.76.67:7667?ttl=0
lcm-spy: lcm-jar
	CLASSPATH=out/lcmtypes/alma_lcmt.jar $(BIN)/lcm-spy --lcm-url="$(LCM_URL)"

# The compiled core (CMakeLists.txt, cpp/) in an editable install: after a C++ change, `make
# native` rebuilds what changed (build/editable, -j2: the machine is shared; ~4 min from
# scratch on 2 cores, a translation unit ~20-90 s). (Not scikit-build-core's rebuild on import:
# processes importing at once, campaign workers, would run the build concurrently.)
SKBUILD_EDITABLE = --no-build-isolation --no-deps -Cbuild-dir=build/editable
native:
	CMAKE_BUILD_PARALLEL_LEVEL=2 $(BIN)/pip install -q $(SKBUILD_EDITABLE) -e .

# The same, built by hand in build/dev (for working on the C++: `make native-dev` after each edit).
native-dev: $(STAMP)
	cmake -S . -B build/dev -G Ninja -DPython_EXECUTABLE=$(abspath $(BIN)/python) >/dev/null
	ninja -C build/dev -j2

# The core's tests (the WBC's, the state estimator's) once under AddressSanitizer +
# UndefinedBehaviorSanitizer (zero findings).
# The Python host is not instrumented, so libasan is preloaded; leaks of the interpreter are
# not ours (detect_leaks=0).
ASAN_LIB = $(shell g++ -print-file-name=libasan.so)
UBSAN_LIB = $(shell g++ -print-file-name=libubsan.so)
test-asan: $(STAMP)
	cmake -S . -B build/asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DALMA_SANITIZE=ON \
	  -DPython_EXECUTABLE=$(abspath $(BIN)/python) >/dev/null
	ninja -C build/asan -j2
	ALMA_NATIVE_PATH=build/asan LD_PRELOAD="$(ASAN_LIB) $(UBSAN_LIB)" \
	  ASAN_OPTIONS=detect_leaks=0:abort_on_error=1 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
	  LD_LIBRARY_PATH=$(shell $(BIN)/python -m cmeel lib) \
	  $(BIN)/python -m pytest -q -p no:cacheprovider tests/control/test_native_terms.py \
	  tests/control/test_native_wbc.py tests/control/test_native_boundary.py tests/control/test_hqp.py \
	  tests/estimation/test_native_estimator.py tests/estimation/test_native_estimator_boundary.py

clean:
	rm -rf out .pytest_cache
