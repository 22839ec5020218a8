# The two commands of the README. Each bootstraps .venv on first use.
.PHONY: demo test bench clean
OUT ?= out/paper

demo:
	./tools/run sm_paper --out $(OUT)

test:
	./tools/run python -m pytest -q

# toppra (requirements/bench.txt) is optional: only bench_optimal's cross-check column needs it.
bench:
	./tools/run python -m pip install --disable-pip-version-check -q -r requirements/bench.txt 2>&1 | grep -v "is ignored" || true
	./tools/run python bench/run_all.py

clean:
	rm -rf build install log out
