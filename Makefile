# Two commands do all the set-up on a fresh clone:
#   make experiment   the paper's closed-loop experiment on the simulated PT326 (bag, figure, metrics)
#   make test         the whole test suite
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
BIN    := $(VENV)/bin
PKGS   := pt326_sim pt326_driver pt326_control pt326_identification
STAMP  := $(VENV)/.installed
OUT    ?=

.PHONY: venv experiment test lint docs colcon mutation clean

venv: $(STAMP)

$(STAMP): requirements.txt $(foreach p,$(PKGS),$(p)/setup.py $(p)/setup.cfg $(p)/package.xml)
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==24.3.1
	$(BIN)/python -m pip install --quiet -r requirements.txt
	$(BIN)/python -m pip install --quiet --no-deps --no-build-isolation --use-pep517 $(foreach p,$(PKGS),-e ./$(p))
	touch $@

experiment: $(STAMP)
	$(BIN)/closed_loop_experiment --params-file params/pt326.yaml $(if $(OUT),--output-dir $(OUT))

test: $(STAMP) lint
	$(BIN)/python -m pytest $(PYTEST_ARGS)

lint: $(STAMP)
	$(BIN)/ruff check .

# Regenerate docs/parameters.md from the nodes' parameter schemas (a test checks it is current).
docs: $(STAMP)
	$(BIN)/python -m pt326_control.parameter_docs

# Mutation testing (mutmut) of the safety and correctness cores against their fast unit tests;
# results in build/mutation/summary.md (docs/mutation.md: the last full run). Not in CI: slow.
#   make mutation                      every module;  make mutation MODULES="interlocks lockstep"
mutation: $(STAMP)
	$(BIN)/python bench/mutation.py $(MODULES)

# Build the packages as a ROS 2 workspace would (install/<pkg>/lib/<pkg>/<executable>).
colcon: $(STAMP)
	$(BIN)/colcon build --base-paths . --build-base build --install-base install

clean:
	rm -rf build install log runs .pytest_cache
