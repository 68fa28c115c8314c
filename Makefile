# Lenscope: `make setup` then `make test`. See README.md.
PYTHON ?= python3.11
VENV   ?= .venv
BIN    := $(VENV)/bin
PY     := $(BIN)/python
SEED   ?= 0
PRESET ?= preview
DENSITY ?= dense
OUT    ?= out
SEEDS  ?= 0-3
CONFIG ?=
GALLERY_SEEDS ?= 0-11

.PHONY: setup readers assets test test-fast scene farm pipeline-check identity addon bench bench-cameras bench-scene \
        bench-render bench-packs bench-shards bench-tuples bench-tuples-labels bench-train bench-memory bench-world \
        bench-silhouettes bench-pack-sources bench-gpu gallery labels-picture clean help

help:
	@echo "make setup                 create $(VENV) and install lenscope with every extra"
	@echo "make assets [ASSETS_STRICT=1]  fetch the CC0 asset library (part of setup)"
	@echo "make readers               pycolmap and nerfstudio's readers for the export tests (part of setup)"
	@echo "make test                  the linter (ruff) and the whole test suite"
	@echo "make test-fast             the linter and the tests without Blender, Cycles, Ray or slow ones"
	@echo "make scene SEED=n [PRESET=test|preview|final|gen1] [DENSITY=sparse|dense] [CONFIG=scene.toml] [GENERATION=1|2]"
	@echo "make farm SEEDS=0-99 [PRESET=...] [DENSITY=...] [CONFIG=scene.toml] [GENERATION=1|2]"
	@echo "make pipeline-check        the paper's reproducibility check at a CPU-sized preset"
	@echo "make identity REF=DIR [WRITE=1]  every seed-determined output against a reference (WRITE=1: make it)"
	@echo "make gallery [GALLERY_SEEDS=0-11]previews and plans of many seeds in docs/world_gallery.png"
	@echo "make labels-picture [SEED=0] [PRESET=preview]  one pose's RGB, depth, normal, semantic, instance, albedo: docs/labels.png"
	@echo "make addon                 build the Blender extension zip into dist/"
	@echo "make bench                 every CPU benchmark; numbers go to docs/performance.md"
	@echo "make bench-gpu             the GPU numbers (on a GPU machine: benchmarks/device_check.sh)"

$(PY):
	$(PYTHON) -m venv $(VENV)

setup: $(PY)
	$(PY) -m pip install --upgrade "pip>=24"
	$(PY) -m pip install -e ".[render,train,farm,dev]"
	@# uniception declares torchvision and torchaudio; PyPI has only their CUDA builds, which do not load
	@# beside a CPU torch (an import raises instead of failing cleanly): remove them where they do not load
	@for m in torchvision torchaudio; do $(PY) -c "import $$m" 2>/dev/null || \
	  { echo "lenscope setup: $$m does not load beside torch $$($(PY) -c 'import torch; print(torch.__version__)'): removed"; \
	    $(PY) -m pip uninstall -y -q $$m; }; done
	$(MAKE) readers
	$(MAKE) assets
	$(PY) -m lenscope.train.engine.warmup
	$(PY) -c "import bpy, torch, OpenEXR, trimesh, embreex, lenscope; print('lenscope setup ok: bpy', bpy.app.version_string, 'torch', torch.__version__)"

# the real tools that read `lenscope export`'s formats back in tests/train/test_export.py (docs/exports.md),
# outside the trainer's dependencies: pycolmap, and nerfstudio's dataparser and ray generator without
# its full install (which pulls CUDA wheels): its import chain on top of the venv needs only these
readers:
	$(PY) -m pip install "pycolmap==4.2.1"
	$(PY) -m pip install --no-deps "nerfstudio==1.1.5" "viser==1.1.1" "msgspec==0.23.0" "websockets==17.4" \
	  "tensorboard==2.22.0" "absl-py==2.5.1"

# the CC0 asset library (docs/assets.md); without it scenes use procedural furniture only. Without
# npm the @pmndrs/assets HDRIs are left out with a message; ASSETS_STRICT=1 makes any missing source
# (apt-get, npm, network) fail this target instead.
assets:
	$(BIN)/lenscope assets fetch$(if $(ASSETS_STRICT), --strict, || echo "lenscope setup: no CC0 asset library (docs/assets.md): procedural furniture only")

test:
	$(BIN)/ruff check .
	$(BIN)/pytest -q tests

# the markers are registered in pyproject.toml; tests/test_markers.py checks that Blender tests carry theirs
test-fast:
	$(BIN)/ruff check .
	$(BIN)/pytest -q -m "not blender and not cycles and not ray and not slow" tests

scene:
	$(BIN)/lenscope scene --seed $(SEED) --preset $(PRESET) --density $(DENSITY) --out $(OUT) $(if $(CONFIG),--config $(CONFIG)) $(if $(GENERATION),--generation $(GENERATION))

farm:
	$(BIN)/lenscope farm --seeds $(SEEDS) --preset $(PRESET) --density $(DENSITY) --out $(OUT) $(if $(CONFIG),--config $(CONFIG)) $(if $(GENERATION),--generation $(GENERATION))

pipeline-check:
	$(BIN)/pytest -q tests/test_pipeline_check.py

# spec, meshes, ground truth, renders, shards and batch digests of a set of seeds against a reference
# written on another commit (benchmarks/identity_digests.py; docs/architecture.md, "Same bytes")
identity:
	$(if $(REF),,$(error REF=DIR is needed))
	$(PY) benchmarks/identity_digests.py $(if $(WRITE),--write,--compare) $(REF)

gallery:
	$(PY) -m lenscope.generator.world_gallery docs/world_gallery.png --seeds $(GALLERY_SEEDS)

# scene SEED's pose 0 through the pipeline (only that pose is rendered) and its six images side by side
labels-picture:
	$(PY) -m lenscope.generator.labels_picture docs/labels.png --seed $(SEED) --preset $(PRESET) --out $(OUT)

addon:
	$(PY) -m lenscope.blender_addon.build --out dist

bench: bench-cameras bench-scene bench-world bench-silhouettes bench-pack-sources bench-render bench-packs bench-shards bench-tuples bench-tuples-labels bench-train bench-memory

bench-cameras:
	$(PY) benchmarks/bench_cameras.py
bench-scene:
	$(PY) benchmarks/bench_scene.py
bench-pack-sources:
	$(PY) benchmarks/bench_pack_sources.py --write
bench-silhouettes:
	$(PY) benchmarks/bench_silhouettes.py --write
bench-world:
	$(PY) benchmarks/bench_world.py --write
bench-render:
	$(PY) benchmarks/bench_render.py
bench-packs:
	$(PY) benchmarks/bench_packs.py
bench-shards:
	$(PY) benchmarks/bench_shards.py
bench-tuples:
	$(PY) benchmarks/bench_tuples.py
bench-tuples-labels:
	$(PY) benchmarks/bench_tuples.py --labels
bench-train:
	$(PY) benchmarks/bench_train.py
bench-memory:
	$(PY) benchmarks/bench_memory.py
bench-gpu:
	$(PY) benchmarks/bench_gpu.py

clean:
	rm -rf out dist build *.egg-info .pytest_cache
