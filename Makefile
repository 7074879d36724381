# The two commands of the README:  make demo  |  make test
# Each creates the virtual environment .venv and installs what it needs by itself.

PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
PIP_INSTALL := $(BIN)/python -m pip install --quiet --disable-pip-version-check -c constraints.txt
STAMP := $(VENV)/.installed
OUT ?= out
# the demo's car: every vehicle parameter off its drawing (none beyond 15 %)
# its reference run at 40, 60, 200 km/h: 60 km/h excites the car body's bounce, which the
# bogie spacing cancels at 40 and 110 km/h (docs/estimation.md)
CAR := body_mass=1.08,body_pitch_inertia=0.92,bogie_mass=0.95,bogie_pitch_inertia=1.06,wheelset_mass=1.04,secondary_stiffness=1.1,secondary_damping=0.85,primary_stiffness=0.9,primary_damping=1.15

.PHONY: demo test test-slow lint clean

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PIP_INSTALL) setuptools
	$(PIP_INSTALL) --no-build-isolation -e '.[test,ros,fleet,view]'
	touch $(STAMP)

demo: $(STAMP)
	@mkdir -p $(OUT)
	rm -rf $(OUT)/main_job
	$(BIN)/python -m ridepsd_ros.main_job --bag bags/run_a --out $(OUT)/main_job --rate 10
	$(BIN)/ridepsd view --bag $(OUT)/main_job/outputs --bag bags/run_a --screenshot $(OUT)/main_job/view.png
	rm -rf $(OUT)/main_job_measured $(OUT)/damper $(OUT)/damper.*
	$(BIN)/python -m ridepsd_ros.main_job --bag bags/measured_healthy \
		--out $(OUT)/main_job_measured --rate 10
	$(BIN)/ridepsd view --bag $(OUT)/main_job_measured/outputs --bag bags/measured_healthy --screenshot $(OUT)/main_job_measured/view.png
	$(BIN)/ridepsd bag analyze bags/measured_damper --out $(OUT)/damper
	$(BIN)/ridepsd view --bag $(OUT)/damper --bag bags/measured_damper --screenshot $(OUT)/damper.view.png
	$(BIN)/ridepsd predict --model moving --speed-kmh 100 --track-class 6 \
		--json $(OUT)/moving_100kmh_fra6.json --plot $(OUT)/moving_100kmh_fra6.png
	$(BIN)/ridepsd compare --speed-kmh 100 --track-class 6 --plot $(OUT)/compare_100kmh.png
	$(BIN)/ridepsd validate fixed
	$(BIN)/ridepsd validate moving
	$(BIN)/ridepsd synthesize --out $(OUT)/measured --seed 1
	$(BIN)/ridepsd estimate $(OUT)/measured/record.csv --out $(OUT)/estimate \
		--truth $(OUT)/measured/truth.json
	rm -rf $(OUT)/car $(OUT)/reference $(OUT)/degrading $(OUT)/degrading.estimate
	$(BIN)/ridepsd synthesize --out $(OUT)/reference --vehicle-factors $(CAR) \
		--channels body_acc,body_front_acc,bogie1_acc,bogie1_front_acc,wheel1_acc \
		--speeds-kmh 40,60,200 --sections-per-speed 2 --section-length-m 400 \
		--thetas 1.2,0.5,2,0.8,1.5,0.6 --seed 3 --phase
	$(BIN)/ridepsd identify $(OUT)/reference/record.csv --out $(OUT)/car \
		--reference 0:0.64512 --reference 1:0.2688 --reference 2:1.0752 \
		--reference 3:0.43008 --reference 4:0.8064 --reference 5:0.32256
	$(BIN)/ridepsd synthesize --out $(OUT)/degrading --vehicle-factors $(CAR) \
		--degrade secondary_damping=0.5@20 --speeds-kmh 80,160 --sections-per-speed 20 \
		--thetas 0.5,1.2,0.15,0.8,0.3,1,0.09,0.6 --seed 4 --phase
	$(BIN)/ridepsd estimate $(OUT)/degrading/record.csv --out $(OUT)/degrading.estimate \
		--params $(OUT)/car/params.toml --truth $(OUT)/degrading/truth.json

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

test: lint
	$(BIN)/python -m pytest

test-slow: $(STAMP)
	$(BIN)/python -m pytest -m slow

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache
