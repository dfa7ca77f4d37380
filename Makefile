# isphr: common tasks. Every target builds in the release profile, so dependencies compile once.
EXP ?= quickstart
JOBS ?=
CARGO ?= cargo
JOBS_FLAG = $(if $(JOBS),--jobs $(JOBS),)

.PHONY: build sweep plot plan status slurm test validate bench fmt clean-results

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

## make bench: speed benchmarks through the runner (wall time, steps, MIPPS, phase split)
bench: build
	./scripts/bench.sh

fmt:
	$(CARGO) fmt --all
