# The two commands of the README. Each bootstraps .venv on first use.
.PHONY: demo test test-quick test-load bench clean
OUT ?= out/paper

demo:
	./tools/run sm_paper --out $(OUT)

test:
	./tools/run python -m pytest -q

# Units, in-process ROS and single-node tests: no whole-graph run, nothing slow (docs/testing.md).
test-quick:
	./tools/run python -m pytest -q -m "not graph and not slow and not load"

# Not part of make test: lock-step determinism under a CPU quota and with processes stopped (docs/testing.md).
test-load:
	./tools/run python -m pytest -q -m load test/test_load.py

# toppra (requirements/bench.txt) is optional: only bench_optimal's cross-check column needs it.
bench:
	./tools/run python -m pip install --disable-pip-version-check -q -r requirements/bench.txt 2>&1 | grep -v "is ignored" || true
	./tools/run python bench/run_all.py

clean:
	rm -rf build install log out
