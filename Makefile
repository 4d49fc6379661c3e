# Two entry points for a fresh machine (see README):
#   make demo   set up, then run the reduced Monte Carlo sweep into results/demo and a quick DEM
#               column collapsed at Gamma = 2 and 3 into results/demo-dem
#   make test   set up, then run the test suite
PYTHON ?= python3
VENV   ?= .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

SUDO   := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: setup liggghts demo test bench bench-dem bench-campaign bench-engines clean clean-cache

setup: $(STAMP) liggghts

# Debian's LIGGGHTS-PUBLIC 3.8.0 (binary /usr/bin/liggghts), installed when missing
liggghts:
	@command -v liggghts >/dev/null 2>&1 || { \
	  $(SUDO) apt-get update -qq && \
	  DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y -qq liggghts liggghts-doc libegl1 >/dev/null; }
	@command -v liggghts >/dev/null 2>&1 || { echo "liggghts could not be installed"; exit 1; }

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: setup
	$(BIN)/dem mc sweep --lw 0:1.3:0.108 --replicas 2 --samples 1000000 --seed 1 --out results/demo
	$(BIN)/dem column collapse --lw 0.4 --seed 1 --preset quick --gamma 2,3 --root results/demo-dem

test: setup
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_mc.py

bench-dem: setup
	$(BIN)/python benchmarks/bench_dem.py

bench-engines: $(STAMP)  ## the MuJoCo engine's speed on a poured column (needs the optional extra: pip install -e '.[mujoco]')
	$(BIN)/python -m pip install --quiet -e '.[mujoco]'
	$(BIN)/python benchmarks/bench_engines.py

bench-campaign: setup
	$(BIN)/python benchmarks/bench_campaign.py

clean-cache:  ## drop compiled Numba kernels (needed after editing dem/mc/kernels.py: Numba does not track inlined helpers)
	find dem -name "*.nbi" -delete -o -name "*.nbc" -delete

clean:
	rm -rf $(VENV) results
