# sgim: the two commands of the README.
#   make run   create .venv if missing, install sgim, run the demo experiment, print where its results are
#   make test  same bootstrap with the test extras, run the whole test suite
#   make bench-explauto  sgim side by side with explauto 1.4.0 on simple-arm (a few minutes; not part of test)
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEMO := runs/demo-$(shell date +%Y%m%d-%H%M%S)

.PHONY: run test bench-explauto clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $@ $(VENV)/.installed

run: $(VENV)/.installed
	$(BIN)/sgim run --env arm-pen-joysticks --algo sagg-riac --episodes 5000 --eval-every 500 --seed 0 --out $(DEMO)

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest

bench-explauto: $(VENV)/.installed
	$(BIN)/python benchmarks/vs_explauto.py

clean:
	rm -rf $(VENV) runs
