# diviseme: set-up, demo, tests and benchmarks. Every target installs what it needs.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
OUT    ?= out/demo
# Blender as a Python module (PyPI bpy 4.5 LTS) needs Python 3.11 exactly, in its own venv
BLENDER_PYTHON ?= python3.11
BVENV  := .venv-blender
# NVIDIA's Omniverse Asset Validator brings its own usd-core: it lives in a venv of its own
OAV    := .venv-oav

.PHONY: setup system-deps old-llvm demo test test-fast bench lint samples interop clean web browser-deps asset-validator

$(VENV)/.stamp: pyproject.toml
	@$(MAKE) --no-print-directory system-deps
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[dev]'
	@touch $@

setup: $(VENV)/.stamp

# Dr.Jit's LLVM backend needs LLVM 19; stock Debian 12 ships 14/15, which abort it.
system-deps:
	@if ! ls /usr/lib/*/libLLVM-19.so* >/dev/null 2>&1 && ! ls /usr/lib/llvm-19/lib/libLLVM*.so* >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing libllvm19 for Dr.Jit's LLVM backend"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm19) >/dev/null 2>&1 \
	      || echo "warning: libllvm19 could not be installed; renders fall back to scalar_rgb"; \
	  else \
	    echo "note: libllvm19 not found and not root; renders fall back to scalar_rgb"; \
	  fi; \
	fi
	@# stream --microphone (sounddevice) loads the system's PortAudio
	@if ! ls /usr/lib/*/libportaudio.so.2* >/dev/null 2>&1; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    (DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libportaudio2 || \
	     (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libportaudio2)) >/dev/null 2>&1 \
	      || echo "warning: libportaudio2 could not be installed; stream --microphone says so"; \
	  else \
	    echo "note: libportaudio2 not found and not root; stream --microphone says so"; \
	  fi; \
	fi

# A test forces an LLVM that Dr.Jit cannot render with (15 or 16) and checks the fall-back to
# scalar_rgb; it skips without one. As root on Debian, add libllvm15 for it (about 25 MB).
old-llvm:
	@if ! ls /usr/lib/*/libLLVM-15.so* /usr/lib/*/libLLVM-16.so* 2>/dev/null | grep -q .; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq libllvm15) >/dev/null 2>&1 \
	      || echo "note: libllvm15 could not be installed; the old-LLVM test will skip"; \
	  fi; \
	fi

# The review player's browser tests need Node.js (20 or newer, for vite) and Chromium.
browser-deps:
	@if ! command -v npm >/dev/null 2>&1 || ! [ -x /usr/bin/chromium ]; then \
	  if [ "$$(id -u)" = "0" ] && command -v apt-get >/dev/null; then \
	    echo "installing chromium (and nodejs, npm if missing) for the review player's tests"; \
	    (apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium \
	      $$(command -v npm >/dev/null 2>&1 || echo nodejs npm)) >/dev/null 2>&1 \
	      || echo "warning: chromium or node could not be installed; the browser tests will skip"; \
	  else \
	    echo "note: node or /usr/bin/chromium not found and not root; the browser tests will skip"; \
	  fi; \
	fi

# diviseme web's page: three.js bundled by vite into plugin/web/player (npm packages from the lock file)
web/node_modules/.package-lock.json: web/package-lock.json
	cd web && npm ci --no-audit --no-fund

plugin/web/player/index.html: web/node_modules/.package-lock.json web/index.html web/vite.config.js $(wildcard web/src/*)
	cd web && npm run build

web: plugin/web/player/index.html

demo: setup
	$(VENV)/bin/diviseme demo -o $(OUT)

# tests/test_asset_validator.py runs its default rules on the bundled head and a shot; it
# skips, saying why, where the venv cannot be built (no network)
$(OAV)/.stamp:
	@($(PYTHON) -m venv $(OAV) && $(OAV)/bin/python -m pip install --quiet \
	  "omniverse-asset-validator[usd,numpy]==1.18.*" && touch $@) \
	  || echo "warning: the Omniverse Asset Validator could not be installed; its test will skip"

asset-validator: $(OAV)/.stamp

test: setup browser-deps old-llvm asset-validator
	@if command -v npm >/dev/null; then $(MAKE) --no-print-directory web; fi
	$(PY) -m ruff check .
	$(PY) -m pytest -q

test-fast: setup
	$(PY) -m pytest -q -m 'not slow'

bench: setup
	$(PY) benchmarks/run.py

.PHONY: eval
eval: setup
	$(PY) eval/articulation.py --json out/eval/eval.json

lint: setup
	$(PY) -m ruff check .

samples: setup
	$(VENV)/bin/diviseme samples sample_stages

$(BVENV)/.stamp:
	$(BLENDER_PYTHON) -m venv $(BVENV)
	$(BVENV)/bin/python -m pip install --quiet "bpy==4.5.*"
	@touch $@

# Blender imports every sample shot and one over ICT-FaceKit (weights, timing, joints, a render)
# and ICT-FaceKit baked with arkit (shape keys, materials, armature at its bind positions)
interop: setup $(BVENV)/.stamp
	$(PY) interop/expected.py -o out/interop
	@# the shots reference the bundled head through USD's search path, as `diviseme env` sets it
	eval "$$($(VENV)/bin/diviseme env)" && $(BVENV)/bin/python interop/blender_check.py out/interop

clean:
	rm -rf $(VENV) $(BVENV) $(OAV) out build *.egg-info .pytest_cache .ruff_cache web/node_modules plugin/web/player
