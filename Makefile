# The two commands of the README:  make demo  |  make test
# Each creates the virtual environment .venv and installs what it needs by itself.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PIP_INSTALL := $(BIN)/python -m pip install --quiet --disable-pip-version-check -c constraints.txt
STAMP := $(VENV)/.installed
OUT ?= out

.PHONY: demo test test-slow lint clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PIP_INSTALL) setuptools
	$(PIP_INSTALL) --no-build-isolation -e '.[test,ros,fleet]'
	touch $(STAMP)

demo: $(STAMP)
	@mkdir -p $(OUT)
	rm -rf $(OUT)/main_job
	$(BIN)/python -m ridepsd_ros.main_job --bag bags/run_a --out $(OUT)/main_job --rate 10
	rm -rf $(OUT)/main_job_measured $(OUT)/damper $(OUT)/damper.*
	$(BIN)/python -m ridepsd_ros.main_job --bag bags/measured_healthy \
		--out $(OUT)/main_job_measured --rate 10
	$(BIN)/ridepsd bag analyze bags/measured_damper --out $(OUT)/damper
	$(BIN)/ridepsd predict --model moving --speed-kmh 100 --track-class 6 \
		--json $(OUT)/moving_100kmh_fra6.json --plot $(OUT)/moving_100kmh_fra6.png
	$(BIN)/ridepsd compare --speed-kmh 100 --track-class 6 --plot $(OUT)/compare_100kmh.png
	$(BIN)/ridepsd validate fixed
	$(BIN)/ridepsd validate moving
	$(BIN)/ridepsd synthesize --out $(OUT)/measured --seed 1
	$(BIN)/ridepsd estimate $(OUT)/measured/record.csv --out $(OUT)/estimate \
		--truth $(OUT)/measured/truth.json

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache
