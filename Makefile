# reflex-gym: the two set-up commands (see README.md).
#   make run   installs the package into .venv and runs the main job on the default world
#   make test  installs the test tools (and the CPU torch + SB3 of the train extra, Ray RLlib
#              of the rllib extra) into .venv and runs the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
OUT    ?= out

.PHONY: run test bench lint clean firmware

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.core: $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.dev: $(VENV)/.core
	$(BIN)/python -m pip install --quiet -e '.[dev,train,rllib]'
	touch $@

run: $(VENV)/.core
	$(BIN)/reflex explore --out $(OUT)/explore

test: $(VENV)/.dev firmware
	$(BIN)/python -m pytest -q

# the Arduino firmware and its simavr harness (the firmware tests run against them); skipped
# with a note when the AVR toolchain is missing (.ci/run installs it)
firmware:
	@if command -v avr-gcc >/dev/null 2>&1 && [ -f /usr/share/arduino/Arduino.mk ] && [ -f /usr/include/simavr/sim_avr.h ]; then \
		$(MAKE) --no-print-directory -s -C hardware/firmware firmware harness >/dev/null; \
	else \
		echo "note: AVR toolchain or simavr missing, firmware tests will skip (apt-get install arduino-mk gcc-avr avr-libc arduino-core-avr libsimavr-dev libsimavrparts1 libelf-dev)"; \
	fi

bench: $(VENV)/.dev
	$(BIN)/python -m bench

lint: $(VENV)/.dev
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache hardware/firmware/build
