# The two commands of the README. Each bootstraps .venv on first use.
.PHONY: demo test bench clean
OUT ?= out/paper

demo:
	./tools/run sm_paper --out $(OUT)

test:
	./tools/run python -m pytest -q

bench:
	./tools/run python bench/run_all.py

clean:
	rm -rf build install log out
