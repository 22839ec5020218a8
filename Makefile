# The two commands of the README. Each bootstraps .venv on first use.
.PHONY: demo test test-quick test-load bench clean
OUT ?= out/paper

demo:
	./tools/run sm_paper --out $(OUT)

test:
	./tools/run python -m pytest -q

# While working: every package's unit tests and the workspace's static checks (docs/testing.md).
QUICK_CHECKS = test/test_architecture.py test/test_package_metadata.py test/test_docs_paths.py \
	test/test_configs.py test/test_node_parameters.py test/test_domain_claims.py
test-quick:
	./tools/run python -m pytest -q -m "not graph and not slow and not load" src $(QUICK_CHECKS)

# Not part of make test: lock-step determinism under a CPU quota and with processes stopped (docs/testing.md).
test-load:
	./tools/run python -m pytest -q -m load test/test_load.py

# toppra (requirements/bench.txt) is optional: only bench_optimal's cross-check column needs it.
bench:
	./tools/run python -m pip install --disable-pip-version-check -q -r requirements/bench.txt 2>&1 | grep -v "is ignored" || true
	./tools/run python bench/run_all.py

clean:
	rm -rf build install log out
