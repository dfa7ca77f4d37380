# isphr: common tasks. Every target builds in the release profile, so dependencies compile once.
EXP ?= quickstart
JOBS ?=
CARGO ?= cargo
JOBS_FLAG = $(if $(JOBS),--jobs $(JOBS),)

.PHONY: build sweep plot plan status slurm test validate bench table1 fmt clean-results

build:
	$(CARGO) build --release

## make sweep EXP=name: run experiments/$(EXP).yaml into results/$(EXP)/
sweep: build
	./target/release/isphr-batch run experiments/$(EXP).yaml $(JOBS_FLAG)

## make plot EXP=name: redraw the figures of results/$(EXP)/ from stored results
plot: build
	./target/release/isphr-batch plot results/$(EXP)

plan: build
	./target/release/isphr-batch plan experiments/$(EXP).yaml

status: build
	./target/release/isphr-batch status results/$(EXP)

## make slurm EXP=name [SLURM_ARGS='--array-max 8 --time 02:00:00 --submit']: SLURM job array (docs/cluster.md)
slurm: build
	./target/release/isphr-batch slurm experiments/$(EXP).yaml $(SLURM_ARGS)

## make test: the test suite (what CI runs)
test:
	$(CARGO) test --release

## make validate: the long validations that are #[ignore]d in `make test`
validate:
	$(CARGO) test --release -- --ignored

## make table1: the paper's Table 1 (dam break B, M = 7200, to t~ = 4), one job at a time on every core
table1: build
	for i in 0 1 2 3; do ./target/release/isphr-batch run experiments/table1.yaml --shard $$i/4 || true; done
	./target/release/isphr-batch merge results/table1
	./target/release/isphr-batch plot results/table1

## make bench: speed benchmarks through the runner (wall time, steps, MIPPS, phase split)
bench: build
	./scripts/bench.sh

fmt:
	$(CARGO) fmt --all
