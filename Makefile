# Two entry points (README "Quick start"): `make demo` and `make test`.
# Both create a local virtual environment in .venv on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test bench gallery clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/fissure run slab --preset quick --force

test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python tests/benchmarks/bench_fem.py --tets 84000
	$(BIN)/python tests/benchmarks/bench_ldem.py
	$(BIN)/python tests/benchmarks/bench_cold_start.py slab

gallery: $(STAMP)
	$(BIN)/python docs/gallery/make_gallery.py

clean:
	rm -rf $(VENV) out
