# volskel: `make demo` runs the main job on the bundled example, `make test` runs the test suite.
# Both create .venv on first use; nothing needs to be installed by hand.
PYTHON ?= python3
VENV   ?= .venv
BIN     = $(VENV)/bin
OUT    ?= out
EXAMPLE = examples/soup_humanoid.glb

.PHONY: demo test install dev bench results clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e .
	touch $@

$(VENV)/.installed-dev: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install -q -e '.[dev]'
	touch $@ $(VENV)/.installed

install: $(VENV)/.installed
dev: $(VENV)/.installed-dev

demo: $(VENV)/.installed
	$(BIN)/volskel predict $(EXAMPLE) -o $(OUT)/ --format all --preview -v
	$(BIN)/volskel features $(EXAMPLE) -o $(OUT)/soup_humanoid.features.npz --grid 88 --png $(OUT)/soup_humanoid_features.png
	@echo "rig: $(OUT)/soup_humanoid_rig.glb (Blender, three.js, Unity, Godot), .txt, .bvh; preview: $(OUT)/soup_humanoid_rig.png"

# Node tools the tests call: the Khronos glTF validator and a headless-Chromium driver for the viewer.
NODE_TOOLS = tools/gltf-validator/node_modules/.installed tools/browser-test/node_modules/.installed
tools/%/node_modules/.installed: tools/%/package.json tools/%/package-lock.json
	@if command -v npm >/dev/null; then cd tools/$* && npm ci --no-audit --no-fund --silent && touch node_modules/.installed; \
	else echo "npm not found: tests that need tools/$* will be skipped"; fi

test: $(VENV)/.installed-dev $(NODE_TOOLS)
	$(BIN)/python -m pytest

bench: $(VENV)/.installed-dev
	$(BIN)/python bench/features.py
	$(BIN)/python bench/predict.py

# docs/results.md: volskel and the baselines on the 0 A.D. test split (needs data/zeroad: volskel data zeroad);
# onnxruntime's fp32 on every CPU, so the figures do not depend on whether the CPU has bf16
results: $(VENV)/.installed-dev
	$(BIN)/volskel eval data/zeroad --split test --method all --backend onnx --out $(OUT)/eval-zeroad-test
	$(BIN)/python bench/results_doc.py $(OUT)/eval-zeroad-test docs

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache
