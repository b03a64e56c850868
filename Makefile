# genudc — the two commands: `make demo` (the main job on the embedded default) and `make test`.
BUILD   ?= build
JOBS    ?= 2
CMAKE   ?= cmake
GENUDC  := $(BUILD)/genudc

DATA    ?= data
.PHONY: all deps build test demo bench test-sanitize fuzz fuzz-build clean bench-data-procedural bench-data-real model-chairs-32 model-real-chairs-32 ablation-chairs-32-joint

all: build

deps:
	@bash third_party/install_deps.sh

build: deps
	@mkdir -p $(BUILD) && $(CMAKE) -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release > $(BUILD)/configure.log 2>&1 || (cat $(BUILD)/configure.log; exit 1)
	@$(CMAKE) --build $(BUILD) -j$(JOBS)

test: build
	cd $(BUILD) && OMP_NUM_THREADS=2 ctest --output-on-failure -j$(JOBS) --timeout 900

demo: build
	OMP_NUM_THREADS=2 bash docs/demo.sh $(GENUDC) demo_out

bench: build
	OMP_NUM_THREADS=2 $(GENUDC) bench ops --json $(BUILD)/bench_ops.json

# Generation benchmarks (docs/results.md): data in $(DATA)/, one command each.
bench-data-procedural: build
	bash bench/benchmark_data.sh $(GENUDC) procedural $(DATA)/procedural
bench-data-real: build
	bash bench/benchmark_data.sh $(GENUDC) real $(DATA)/real

# Retrains the shipped model models/chairs-32 from scratch (hours on 2 cores), exports and evaluates it.
model-chairs-32: build
	DATA=$(DATA) bash bench/train_model.sh $(GENUDC) chairs-32
# The same for models/real-chairs-32 (the 64 Sweet Home 3D chairs) and for the joint F+V ablation.
model-real-chairs-32: build
	DATA=$(DATA) bash bench/train_model.sh $(GENUDC) real-chairs-32
ablation-chairs-32-joint: build
	DATA=$(DATA) bash bench/train_model.sh $(GENUDC) chairs-32-joint

test-sanitize: deps
	@mkdir -p build-sanitize && $(CMAKE) -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DGENUDC_SANITIZE=ON > build-sanitize/configure.log 2>&1 || (cat build-sanitize/configure.log; exit 1)
	@$(CMAKE) --build build-sanitize -j$(JOBS)
	cd build-sanitize && OMP_NUM_THREADS=2 ASAN_OPTIONS=detect_leaks=0 GENUDC_QUICK=1 ctest --output-on-failure -j$(JOBS) --timeout 1800

# libFuzzer targets for every loader (docs/robustness.md): clang 14, ASan + UBSan, -O1, FUZZ_SECONDS each.
# `make fuzz-build` compiles only the loaders (tests/fuzz/CMakeLists.txt); ccache is used when installed.
FUZZ_BUILD   ?= build-fuzz
FUZZ_SECONDS ?= 45
CCACHE_LAUNCHER := $(if $(shell command -v ccache),-DCMAKE_CXX_COMPILER_LAUNCHER=ccache)
fuzz-build: deps
	@mkdir -p $(FUZZ_BUILD) && $(CMAKE) -S . -B $(FUZZ_BUILD) -DCMAKE_BUILD_TYPE=Fuzz -DGENUDC_FUZZ=ON $(CCACHE_LAUNCHER) \
	  -DCMAKE_CXX_COMPILER=clang++-14 > $(FUZZ_BUILD)/configure.log 2>&1 || (cat $(FUZZ_BUILD)/configure.log; exit 1)
	@$(CMAKE) --build $(FUZZ_BUILD) -j$(JOBS) --target genudc_fuzzers
fuzz: fuzz-build
	bash tests/fuzz/run.sh $(FUZZ_BUILD) $(FUZZ_SECONDS)

clean:
	rm -rf $(BUILD) build-sanitize $(FUZZ_BUILD)
