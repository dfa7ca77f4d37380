# isphr: common tasks. Every target builds in the release profile, so dependencies compile once.
EXP ?= quickstart
JOBS ?=
CARGO ?= cargo
# the binary, wherever cargo puts it (CARGO_TARGET_DIR, if set, else ./target)
BIN := $(or $(CARGO_TARGET_DIR),target)/release/isphr-batch
JOBS_FLAG = $(if $(JOBS),--jobs $(JOBS),)

.PHONY: build sweep plot plan status slurm test validate bench table1 fmt clean-results

build:
	$(CARGO) build --release

## make sweep EXP=name: run experiments/$(EXP).yaml into results/$(EXP)/
sweep: build
	$(BIN) run experiments/$(EXP).yaml $(JOBS_FLAG)

## make plot EXP=name: redraw the figures of results/$(EXP)/ from stored results
plot: build
	$(BIN) plot results/$(EXP)

plan: build
	$(BIN) plan experiments/$(EXP).yaml

status: build
	$(BIN) status results/$(EXP)

## make slurm EXP=name [SLURM_ARGS='--array-max 8 --time 02:00:00 --submit']: SLURM job array (docs/cluster.md)
slurm: build
	$(BIN) slurm experiments/$(EXP).yaml $(SLURM_ARGS)

## make test: the test suite (what CI runs)
test:
	$(CARGO) test --release

## make validate: the long validations that are #[ignore]d in `make test`
validate:
	$(CARGO) test --release -- --ignored

## make table1: the paper's Table 1 (dam break B, M = 7200, to t~ = 4), one job at a time on every core
table1: build
	for i in 0 1 2 3; do $(BIN) run experiments/table1.yaml --shard $$i/4 || true; done
	$(BIN) merge results/table1
	$(BIN) plot results/table1

## make bench: speed benchmarks through the runner (wall time, steps, MIPPS, phase split)
bench: build
	./scripts/bench.sh

fmt:
	$(CARGO) fmt --all
