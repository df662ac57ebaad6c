# The two entry points of the README. Both run the set-up first (idempotent, skips what is there).
SHELL := /bin/bash
.DEFAULT_GOAL := help

ORT_DYLIB_PATH ?= $(firstword $(wildcard $(CURDIR)/.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so.*))
export ORT_DYLIB_PATH
# Incremental caches only pay off when editing; in `make test` they are gigabytes of disk.
test: export CARGO_INCREMENTAL = 0

.PHONY: help setup test check fmt bench train demo

help:
	@echo "make test    set up, then formatting, clippy (warnings denied) and every test"
	@echo "make bench   the benchmarks recorded in docs/benchmarks.md"
	@echo "make train   the detector chain: twin scenes → R2O + labels → train → export → eval (not CI)"
	@echo "make demo    the local stack on the twin: a task of goal poses, placed by the robot"

setup:
	@bash scripts/setup.sh

# What CI runs (.ci/run calls exactly this).
test: setup
	cargo fmt --all --check
	cargo clippy --workspace --all-targets --all-features -- -D warnings
	cargo test --workspace --all-features

# generate → convert → train (train/.venv with PyTorch, ~60 min on 2 cores) → export → evaluate
train: setup
	bash train/run.sh

demo: setup
	cargo build -p pillow-sim -p edge-controller -p vision-host -p pillowctl
	target/debug/pillowctl demo

bench: setup
	cargo bench -p pillow-protocol --bench codec
	cargo bench -p pillow-sim --bench twin
	cargo run -p niryo-one --release --example ik_bench
