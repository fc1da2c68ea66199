# trajx-rs: the two commands of the README (`make demo`, `make test`) and the set-up they share.
# Every target sets itself up on a machine that has only the Rust toolchain and Python with pip;
# everything it fetches comes from crates.io or PyPI, into folders that git ignores, except the
# GStreamer packages of the live-source tests, which come from Debian (`setup-gstreamer`).

SHELL := /bin/bash
ORT_VERSION := 1.31.1
ORT_DIR := $(CURDIR)/.cache/onnxruntime
ORT_LIB := $(ORT_DIR)/libonnxruntime.so.$(ORT_VERSION)
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python

# Read by trajx-detect (ort load-dynamic) and by tests that call Python (mcap reader, pandas).
export ORT_DYLIB_PATH := $(ORT_LIB)
export TRAJX_PYTHON := $(PY)

# OTAnalytics (PyPI, GPL-3.0), the real client of our .ottrk files, needs Python 3.12: its own
# venv, made by `setup-otanalytics` (bin/trajx-rs/tests/otanalytics.rs runs it headless).
OTA_VENV := $(CURDIR)/.venv-otanalytics
PY312 := $(shell for p in python3.12 $$HOME/.pyenv/versions/3.12*/bin/python3.12; do \
	"$$p" --version >/dev/null 2>&1 && { echo "$$p"; break; }; done)
export TRAJX_OTANALYTICS_PYTHON := $(OTA_VENV)/bin/python

.PHONY: setup setup-gstreamer demo test bench bench-compare clean-setup setup-otanalytics bench-report
.PHONY: setup-fleet fleet-test fleet-demo fleet-bench
.PHONY: soak

# npm's @foxglove/schemas (pinned by tools/foxglove-schemas/package-lock.json) as JSON files, for
# the tests that validate every Foxglove message we write against Foxglove's published schemas.
FOXGLOVE_SCHEMAS := $(CURDIR)/tools/foxglove-schemas/jsonschema/VERSION

setup: $(ORT_LIB) $(VENV)/.stamp $(FOXGLOVE_SCHEMAS)

$(FOXGLOVE_SCHEMAS): tools/foxglove-schemas/package-lock.json tools/foxglove-schemas/dump.js
	cd tools/foxglove-schemas && npm ci --ignore-scripts --no-audit --no-fund --silent && node dump.js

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

# Without Python 3.12 the venv is not made and the OTAnalytics test fails saying so.
setup-otanalytics: $(OTA_VENV)/.stamp

$(OTA_VENV)/.stamp: scripts/otanalytics-requirements.txt
	@if [ -z "$(PY312)" ]; then \
		echo "NOTICE: python3.12 not found: OTAnalytics 0.7.5 needs Python 3.12; the OTAnalytics" \
			"test (bin/trajx-rs/tests/otanalytics.rs) will fail until it is installed"; \
	else \
		$(PY312) -m venv $(OTA_VENV) && \
		$(OTA_VENV)/bin/python -m pip install --quiet -r scripts/otanalytics-requirements.txt && \
		touch $@; \
	fi

demo: setup
	cargo run --release --locked -p trajx-rs -- --log warn demo

test: setup setup-gstreamer setup-otanalytics
	cargo nextest run --workspace --locked --no-fail-fast
	cargo test --workspace --locked --doc
	@if pkg-config --exists gstreamer-app-1.0 2>/dev/null; then \
		echo "live GStreamer source (feature live)"; \
		cargo nextest run -p trajx-detect --features live --locked --test live; \
	else \
		echo "NOTICE: GStreamer's development files are missing (no root or no apt-get):" \
			"the live-source tests (feature live) did not run"; \
	fi
	@if pkg-config --exists gstreamer-app-1.0 2>/dev/null && \
		dpkg -s gstreamer1.0-plugins-good gstreamer1.0-libav >/dev/null 2>&1; then \
		echo "the daemon on a live GStreamer stream (feature live)"; \
		cargo nextest run -p trajx-rs --features live --locked --test cli -E 'test(/live/)'; \
	else \
		echo "NOTICE: GStreamer's good and libav plugins are missing: the daemon's live-stream" \
			"test did not run"; \
	fi
	$(MAKE) --no-print-directory fleet-test

# The live GStreamer source (trajx-detect feature `live`) builds against Debian's GStreamer
# development packages; its tests use the base plugins (videotestsrc, videoconvert, appsink) and
# the daemon's live test plays the H.264 clip through qtdemux (good) and avdec_h264 (libav):
# installed from Debian where this runs as root with apt-get.
GST_PACKAGES := libgstreamer1.0-dev libgstreamer-plugins-base1.0-dev gstreamer1.0-plugins-base \
	gstreamer1.0-plugins-good gstreamer1.0-libav pkg-config

setup-gstreamer:
	@if command -v dpkg >/dev/null && ! dpkg -s $(GST_PACKAGES) >/dev/null 2>&1; then \
		if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
			echo "installing $(GST_PACKAGES) from Debian"; \
			apt-get install -y -qq --no-install-recommends $(GST_PACKAGES) >/dev/null 2>&1 || \
				{ apt-get update -qq >/dev/null && \
				  apt-get install -y -qq --no-install-recommends $(GST_PACKAGES) >/dev/null; } || \
				echo "NOTICE: could not install GStreamer from Debian"; \
		else \
			echo "NOTICE: not root or no apt-get: GStreamer's packages are not installed"; \
		fi; \
	fi

bench: setup
	cargo bench --workspace --locked

# The side-by-side comparisons against Python peers (OpenCV, onnxruntime, motpy / ioutrack-rs /
# filterpy) on the same inputs, reading the criterion results of `make bench`; prints ratios.
bench-compare: bench
	$(PY) -m pip install --quiet -r crates/trajx-track/requirements.txt -r crates/trajx-detect/requirements.txt
	$(PY) crates/trajx-geometry/scripts/bench_vs_opencv.py target
	$(PY) crates/trajx-detect/scripts/bench_compare.py --threads 1
	$(PY) crates/trajx-detect/scripts/bench_compare.py --threads 1 --interleave 40
	$(PY) crates/trajx-track/scripts/compare_trackers.py --criterion target/criterion

# One side-by-side report against the peers (OpenCV, filterpy, ioutrack-rs, Python mcap,
# onnxruntime, protobuf; pinned in benches/report/requirements.txt), interleaved in one run,
# pinned to one core, written to benches/REPORT.md; also the rows without a peer (replay speed
# and memory, the live daemon's latency over loopback, the detector's pre+post share, JSON
# against protobuf in MCAP). About 6 min of measuring plus the release builds; not part of
# `make test`.
bench-report: setup
	$(PY) -m pip install --quiet -r benches/report/requirements.txt
	$(PY) benches/report/run.py

# The soak (issue 22): 24 simulated hours at 20 vehicles per minute through the live daemon over
# loopback (in process, paused tokio clock), release build; memory, open tracks and file
# descriptors stay flat and every crossing vehicle comes out exactly once. Figures into
# benches/results/soak.json. Not part of `make test`; `TRAJX_SOAK_HOURS=1 make soak` for a short one.
soak:
	TRAJX_SOAK_REPORT=$(CURDIR)/benches/results/soak.json cargo nextest run --release -p trajx-daemon \
		--locked --test soak --run-ignored only --no-capture

clean-setup:
	rm -rf $(CURDIR)/.cache $(VENV) $(OTA_VENV) $(FLEET_VENV) tools/foxglove-schemas/node_modules tools/foxglove-schemas/jsonschema

# The fleet job (fleet/replay_fleet.py: trajx-rs replay + export --format parquet per recording
# as a Ray task) in its own venv: Ray is a large install (~45 s) the rest does not need.
FLEET_VENV := $(CURDIR)/.venv-fleet
FLEET_PY := $(FLEET_VENV)/bin/python

setup-fleet: $(FLEET_VENV)/.stamp

$(FLEET_VENV)/.stamp: fleet/requirements.txt
	python3 -m venv $(FLEET_VENV)
	$(FLEET_PY) -m pip install --quiet -r fleet/requirements.txt
	touch $@

# On a local Ray with two worker slots, 8 simulated recordings of 20 s: Ray against one after
# another (same bytes), a worker killed by its pid, re-runs with the same and a changed --set, a
# broken recording. About 1 minute; part of `make test`.
fleet-test: setup-fleet
	cargo build --locked -p trajx-rs
	$(FLEET_PY) fleet/test_fleet.py --binary target/debug/trajx-rs

# 8 simulated recordings (two sites, different seeds and days), the fleet job on a local Ray,
# then DuckDB over the dataset: vehicles per lane and hour, time-headway percentiles.
fleet-demo: setup-fleet
	cargo build --release --locked -p trajx-rs
	rm -rf out/fleet-demo
	$(FLEET_PY) fleet/make_recordings.py out/fleet-demo/recordings --count 8 --duration-secs 300 \
		--binary target/release/trajx-rs
	$(FLEET_PY) fleet/replay_fleet.py out/fleet-demo/recordings --out out/fleet-demo/dataset \
		--binary target/release/trajx-rs --num-cpus 2 --summary out/fleet-demo/summary.json
	$(FLEET_PY) fleet/query_demo.py out/fleet-demo/dataset

# recordings/s and trajectories/s against 1 and 2 Ray worker slots, one simulated hour per
# recording, with the split between replay, export and Ray's overhead (not a test).
fleet-bench: setup-fleet
	cargo build --release --locked -p trajx-rs
	$(FLEET_PY) fleet/bench_fleet.py --binary target/release/trajx-rs --recordings 4 \
		--duration-secs 3600 --workers 1 2 --out out/fleet-bench
