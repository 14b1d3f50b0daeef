# The two commands of the README, and the steps they are made of.
JOBS ?= $(shell nproc)
KEEPOUT := build/release/keepout

.PHONY: demo test check bench setup release headless asan tsan fuzz test-release test-headless test-asan test-tsan test-fuzz test-slurm soak clean

# the main job, at demo scale (about a minute on 2 cores)
demo: release
	./scripts/demo.sh $(KEEPOUT)

# the whole test suite: release build (C++ and Python), the core alone (the
# headless preset: installed, linked against, no GUI library), the ASan/UBSan build,
# the threads under ThreadSanitizer, an experiment through a one-node Slurm
# cluster, and every fuzzer briefly (docs/RELIABILITY.md, docs/CLUSTER.md)
test: test-release test-headless test-asan test-tsan test-slurm test-fuzz
# every component is needed: a package that cannot be installed is an error here
test: export KEEPOUT_SETUP_STRICT = 1

# the quick tier, while working: the release build and every test of it but
# the README's tour (CTest label slow); make test is what CI runs
check: release
	./scripts/stage.sh check ctest --preset release -j $(JOBS) -LE slow

# speed on this machine, kept under bench/results/ (docs/PERFORMANCE.md)
bench: release
	./scripts/bench.sh

setup:
	./scripts/setup.sh

release: setup
	cmake --preset release >/dev/null
	./scripts/stage.sh build-release cmake --build --preset release -j $(JOBS)

# the core alone (docs/INSTALL.md): no viewer, robots, SSL, Python or tests
headless:
	./scripts/setup.sh core
	cmake --preset headless >/dev/null
	./scripts/stage.sh build-headless cmake --build --preset headless -j $(JOBS)

test-headless: headless
	./scripts/stage.sh test-headless ./scripts/install-test.sh build/headless --headless

asan: setup
	cmake --preset asan >/dev/null
	./scripts/stage.sh build-asan cmake --build --preset asan -j $(JOBS)

test-release: release
	./scripts/stage.sh test-release ctest --preset release -j $(JOBS)

test-asan: asan
	./scripts/stage.sh test-asan ctest --preset asan -j $(JOBS)

tsan: setup
	cmake --preset tsan >/dev/null
	./scripts/stage.sh build-tsan cmake --build --preset tsan -j $(JOBS)

test-tsan: tsan
	./scripts/stage.sh test-tsan ctest --preset tsan -j $(JOBS)

# an experiment as a Slurm job array and its merge, on a local one-node
# cluster (root: it starts slurmctld, slurmd and munged, and stops them)
test-slurm: release
	./scripts/stage.sh test-slurm ./scripts/slurm-test.sh

# each libFuzzer target for 20 s, after its kept regression inputs, one a core (scripts/fuzz.sh)
test-fuzz: setup
	./scripts/stage.sh test-fuzz ./scripts/fuzz.sh all 20

# 50 SIGKILLs of a running experiment, each resumed (scripts/soak.sh); not part of test
soak: release
	./scripts/soak.sh 50 $(KEEPOUT)

clean:
	rm -rf build
