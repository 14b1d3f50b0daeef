# The two commands of the README, and the steps they are made of.
JOBS ?= $(shell nproc)
KEEPOUT := build/release/keepout

.PHONY: demo test bench setup release asan test-release test-asan clean

# the main job, at demo scale (about a minute on 2 cores)
demo: release
	./scripts/demo.sh $(KEEPOUT)

# the whole test suite: release build, then the sanitizer build
test: test-release test-asan

# speed on this machine, kept under bench/results/ (docs/PERFORMANCE.md)
bench: release
	./scripts/bench.sh

setup:
	./scripts/setup.sh

release: setup
	cmake --preset release >/dev/null
	cmake --build --preset release -j $(JOBS)

asan: setup
	cmake --preset asan >/dev/null
	cmake --build --preset asan -j $(JOBS)

test-release: release
	ctest --preset release -j $(JOBS)

test-asan: asan
	ctest --preset asan -j $(JOBS)

clean:
	rm -rf build
