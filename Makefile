# firesim: `make demo` runs the default scene, `make test` the test suite (both set up first).
SHELL := /bin/bash
PY := .venv/bin/python
export WARP_CACHE_PATH ?= $(HOME)/.cache/firesim/warp
DEMO_SCENE ?= scenes/match_bend.toml
DEMO_OUT ?= out/demo
# the demo: match_bend's first 8 s at 2.5 mm fluid cells and a 2 ms step (the scene: 20 s at 1.9 mm and 1 ms), under 5 minutes on 2 CPU cores
DEMO_ARGS ?= --set domain.resolution=30 --set time.max_dt=0.002 --frames 240

.PHONY: setup demo test test-slow bench clean
setup:
	@bash scripts/setup.sh

demo: setup
	@.venv/bin/firesim run $(DEMO_SCENE) --out $(DEMO_OUT) --force $(DEMO_ARGS)
	@echo "demo output: $(abspath $(DEMO_OUT)) (run.json, VDB frames, meshes)"

test: setup
	@.venv/bin/lint-imports --no-cache >/dev/null || { .venv/bin/lint-imports --no-cache; exit 1; }
	@echo "make test: import layers kept (sim > coupling > fluid | solid; lint-imports)"
	@$(PY) -m pytest -q tests; rc=$$?; \
	if [ $$rc -eq 5 ]; then echo "make test: pytest collected no tests" >&2; exit 1; fi; exit $$rc

test-slow: setup
	@$(PY) -m pytest -q -m slow -o addopts="" tests

bench: setup
	@.venv/bin/firesim bench --device cpu --res 32,64

clean:
	rm -rf out .pytest_cache
