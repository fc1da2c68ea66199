# trajx-rs: the two commands of the README (`make demo`, `make test`) and the set-up they share.
# Every target sets itself up on a machine that has only the Rust toolchain and Python with pip;
# everything it fetches comes from crates.io or PyPI, into folders that git ignores.

SHELL := /bin/bash
ORT_VERSION := 1.31.1
ORT_DIR := $(CURDIR)/.cache/onnxruntime
ORT_LIB := $(ORT_DIR)/libonnxruntime.so.$(ORT_VERSION)
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python

# Read by trajx-detect (ort load-dynamic) and by tests that call Python (mcap reader, pandas).
export ORT_DYLIB_PATH := $(ORT_LIB)
export TRAJX_PYTHON := $(PY)

.PHONY: setup demo test bench bench-compare clean-setup

setup: $(ORT_LIB) $(VENV)/.stamp

# ONNX Runtime is taken out of the PyPI wheel (it ships libonnxruntime.so); nothing is installed
# into the system Python.
$(ORT_LIB):
	mkdir -p $(ORT_DIR)/wheel
	python3 -m pip download --quiet --no-deps --only-binary=:all: --platform manylinux_2_28_x86_64 \
		--python-version 3.11 onnxruntime==$(ORT_VERSION) -d $(ORT_DIR)/wheel
	python3 scripts/extract_ort.py $(ORT_DIR)/wheel $(ORT_DIR) $(ORT_VERSION)

$(VENV)/.stamp: scripts/requirements.txt
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet -r scripts/requirements.txt
	touch $@

demo: setup
	cargo run --release --locked -p trajx-rs -- --log warn demo

test: setup
	cargo nextest run --workspace --locked --no-fail-fast
	cargo test --workspace --locked --doc

bench: setup
	cargo bench --workspace

# The side-by-side comparisons against Python peers (OpenCV, onnxruntime, motpy / ioutrack-rs /
# filterpy) on the same inputs, reading the criterion results of `make bench`; prints ratios.
bench-compare: bench
	$(PY) -m pip install --quiet -r crates/trajx-track/requirements.txt -r crates/trajx-detect/requirements.txt
	$(PY) crates/trajx-geometry/scripts/bench_vs_opencv.py target
	$(PY) crates/trajx-detect/scripts/bench_compare.py --threads 1
	$(PY) crates/trajx-track/scripts/compare_trackers.py --criterion target/criterion

clean-setup:
	rm -rf $(CURDIR)/.cache $(VENV)
