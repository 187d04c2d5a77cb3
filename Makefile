# sgim: the two commands of the README.
#   make run   create .venv if missing, install sgim, run the demo (sgim-saht on Setup1), print where its figures are
#   make test  same bootstrap with the test extras, run the whole test suite
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
DEMO := runs/demo-$(shell date +%Y%m%d-%H%M%S)

.PHONY: run test clean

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
	$(BIN)/sgim run --env arm-pen-joysticks --algo sgim-saht --episodes 5000 --eval-every 500 --seed 0 --out $(DEMO)
	@echo "figures: $(DEMO)/learning_curves.png (test error per task), chime_timeline.png (when each task emerged),"
	@echo "         hierarchy_merged.png (one H: model edges and procedure pairs), strategies.png, teachers.png"

test: $(VENV)/.installed-test
	$(BIN)/python -m pytest

clean:
	rm -rf $(VENV) runs

# Benchmarks (not part of make test): see benchmarks/*.py and benchmarks/results/
.PHONY: bench-impb bench-sgimpb bench-setup2 bench-explauto
bench-impb: $(VENV)/.installed
	$(BIN)/python benchmarks/impb_setup1.py
bench-sgimpb: $(VENV)/.installed
	$(BIN)/python benchmarks/sgimpb_setup1.py
bench-setup2: $(VENV)/.installed
	$(BIN)/python benchmarks/setup2.py
bench-explauto: $(VENV)/.installed
	$(BIN)/python benchmarks/vs_explauto.py
.PHONY: bench-full-run
bench-full-run: $(VENV)/.installed
	$(BIN)/python benchmarks/full_run.py
.PHONY: bench-scaling
bench-scaling: $(VENV)/.installed
	$(BIN)/python benchmarks/scaling.py --algorithms sagg-riac,im-pb,sgim-pb --max 1000000

.PHONY: bench-chime
bench-chime: $(VENV)/.installed
	$(BIN)/python benchmarks/chime_setup3.py
.PHONY: bench-chime-setups12
bench-chime-setups12: $(VENV)/.installed
	$(BIN)/python benchmarks/chime_setups12.py
.PHONY: bench-batch
bench-batch: $(VENV)/.installed
	$(BIN)/python benchmarks/batch.py
