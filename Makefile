# lowg rover: `make evolve` (the main job) and `make test` (the whole suite, what CI runs);
# `make test-fast`: the loop to run while editing (no ROS processes, no Ray, nothing slow).
# Both create .venv from nothing on first use.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= $(MUJOCO_GL)

.PHONY: venv test test-fast lint evolve bench clean render-deps

venv: $(STAMP)

# setup.py's KERNEL_REQUIRES and GPU_REQUIRES, quoted for the shell: what MuJoCo Warp's
# kernel compile imports
KERNEL_DEPS = $(shell $(PYTHON) -c "import ast; tree = ast.parse(open('setup.py').read()); \
  print(' '.join(repr(r) for node in tree.body if isinstance(node, ast.Assign) \
  and getattr(node.targets[0], 'id', '') in ('KERNEL_REQUIRES', 'GPU_REQUIRES') \
  for r in ast.literal_eval(node.value)))")

# pip compiles every module here, on purpose: the environment may set
# PYTHONDONTWRITEBYTECODE, and then a module pip did not compile is compiled again by every
# process that imports it (tried with --no-compile on 2026-12-24: the suite crawled)
$(STAMP): setup.py setup.cfg
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet $(KERNEL_DEPS)
	@# MuJoCo Warp compiles its kernels from the source tree (about 30 s of one core, once
	@# per machine: Warp's kernel cache) while pip installs the rest on the other core
	$(BIN)/python -m lowg_rover_sim.warp_physics > $(VENV)/warp-kernels.log 2>&1 & \
	  $(BIN)/pip install --quiet -e '.[ros,test,gpu]'; installed=$$?; wait; exit $$installed
	touch $(STAMP)

# Offscreen rendering (lowg-render) needs an EGL or OSMesa driver from the system: Mesa's
# EGL (libegl1 libegl-mesa0, with the llvmpipe DRI driver libgl1-mesa-dri) is the default,
# OSMesa (libosmesa6) the fallback. Nothing is installed when one of them already works.
render-deps: $(STAMP)
	@probe='import mujoco; mujoco.Renderer(mujoco.MjModel.from_xml_string("<mujoco/>"), 16, 16).close()'; \
	for gl in egl osmesa; do \
	  MUJOCO_GL=$$gl PYOPENGL_PLATFORM=$$gl $(BIN)/python -c "$$probe" >/dev/null 2>&1 && exit 0; \
	done; \
	sudo=; [ "$$(id -u)" = 0 ] || sudo='sudo -n'; \
	if command -v apt-get >/dev/null && $$sudo apt-get update -qq && \
	   DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq --no-install-recommends \
	     libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6 >/dev/null; then \
	  echo 'render-deps: installed libegl1 libegl-mesa0 libgl1-mesa-dri libosmesa6'; \
	else \
	  echo 'render-deps: could not install EGL/OSMesa (apt-get as root); lowg-render will not work'; \
	fi

lint: $(STAMP)
	$(BIN)/ruff check .

# two pytest-xdist workers (TEST_JOBS=0: one process); test/conftest.py says how they share
TEST_JOBS ?= 2
XDIST = $(if $(filter-out 0,$(TEST_JOBS)),-n $(TEST_JOBS) --dist loadgroup --no-loadscope-reorder)

test: $(STAMP) render-deps lint
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(BIN)/python -m pytest -q $(XDIST)

# markers: test/conftest.py; under 90 s on 2 cores (benchmarks/README.md)
test-fast: $(STAMP)
	ROS_DOMAIN_ID=$${ROS_DOMAIN_ID:-42} $(BIN)/python -m pytest -q $(XDIST) \
	  -m 'not ros and not ray and not slow'

evolve: $(STAMP) render-deps
	$(BIN)/lowg-evolve --config config/evolve_quick.yaml --out runs/moon_snn_de --force
	$(BIN)/lowg-record --genome runs/moon_snn_de/best.npz --task moon --steps 1000 --seed 0 \
	  --out runs/moon_snn_de/gait_bag --force
	$(BIN)/lowg-render --bag runs/moon_snn_de/gait_bag --task moon --out runs/moon_snn_de/gait.mp4 --no-shadows \
	  --force

bench: $(STAMP)
	$(BIN)/lowg-bench --task moon --json
	$(BIN)/lowg-bench --task ant --json

clean:
	rm -rf $(VENV) build install log *.egg-info
