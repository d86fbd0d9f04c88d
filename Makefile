# dusk: two commands do everything.
#   make demo   build, start a local farm (coordinator + workers), render an
#               animation on it through the client, then the sample scenes
#   make test   build, then run every check CI runs
# Each does its own set-up: cargo fetches and builds the Rust dependencies.

CARGO ?= cargo
PYTHON ?= python3
VENV := .venv
VENV_PY := $(VENV)/bin/python
RELEASE_BIN := target/release
# The end-to-end tests run the test profile's binaries, which `make unit`
# has already compiled (no second, LTO build).
E2E_BIN := target/debug
FARM_DATA := out/farm
DEMO_OUT := out/demo
DEMO_SCENES := minimal reflections refractions glossy dof aa phong

.PHONY: openapi openapi-check demo farm-demo gallery cityscape test test-infra build test-bins lint unit scenes-check e2e client-tests venv tools postgres chromium dashboard-shots bench bench-farm bench-store bench-flood bench-embree bench-cityscape bench-looks accuracy-cityscape sky-strip sky-convergence convergence accuracy-adaptive fuzz fuzz-build clean

demo: build venv farm-demo
	@mkdir -p $(DEMO_OUT)
	@for s in $(DEMO_SCENES); do \
		$(RELEASE_BIN)/dusk-render scenes/$$s.json -o $(DEMO_OUT)/$$s.png --quiet || exit 1; \
		echo "rendered scenes/$$s.json -> $(DEMO_OUT)/$$s.png"; \
	done
	@$(RELEASE_BIN)/dusk-render scenes/aa.json -o $(DEMO_OUT)/aa_off.png --aa 1 --quiet
	@echo "rendered scenes/aa.json with --aa 1 (anti-aliasing off) -> $(DEMO_OUT)/aa_off.png"
	@$(RELEASE_BIN)/dusk-render scenes/fog.json -o $(DEMO_OUT)/fog.png --quiet
	@$(RELEASE_BIN)/dusk-render scenes/fog.json -o $(DEMO_OUT)/fog_off.png --set sky.fog=false --quiet
	@echo "rendered scenes/fog.json with and without fog -> $(DEMO_OUT)/fog.png, fog_off.png"
	@$(RELEASE_BIN)/dusk-render animate scenes/keyframes.json --out $(DEMO_OUT)/keyframes/%04d.png --quiet
	@echo "rendered the 20 keyframed frames of scenes/keyframes.json -> $(DEMO_OUT)/keyframes/"
	@$(MAKE) --no-print-directory sky-strip
	@echo "demo images are in $(CURDIR)/$(DEMO_OUT)/"

# A preview of the cityscape on a local farm (a coordinator and two workers
# of one thread each) through the client's own overrides: every 22nd frame
# at 256×256, then a video of them. deploy/local/farm.sh stops everything
# it started.
PREVIEW_OUT := $(DEMO_OUT)/cityscape_preview
farm-demo: build venv
	@rm -rf $(FARM_DATA) $(PREVIEW_OUT)
	deploy/local/farm.sh --data $(FARM_DATA) --workers 2 --threads 1 -- \
		$(VENV)/bin/dusk submit scenes/cityscape.py --frames 0-509x22 --size 256x256 --tile 128 \
		--name cityscape-preview --wait --out $(PREVIEW_OUT) --video $(DEMO_OUT)/cityscape_preview.mp4
	@echo "the farm rendered a preview of scenes/cityscape.py: frames in $(PREVIEW_OUT)/, video $(DEMO_OUT)/cityscape_preview.mp4 (logs in $(FARM_DATA)/logs/)"

# The whole cityscape, 510 frames at 1024×1024, on the local farm (hours on
# this 2-core machine; BENCHMARKS.md has the measured cost per frame). The
# farm's data folder persists and the submission has a fixed client token,
# so an interrupted run resumes where it stopped when run again.
# Whole frames a task: with 510 frames for 2 workers each frame is prepared
# once and nothing is assembled (25.3 minutes; tiles of 128 took 31.4, with
# the same bytes: BENCHMARKS.md "The whole sunset through make cityscape").
cityscape: build venv
	deploy/local/farm.sh --data out/farm-cityscape --workers 2 --threads 1 -- \
		$(VENV)/bin/dusk submit scenes/cityscape.py --name cityscape \
		--client-token cityscape-1024-physical --wait --out out/cityscape --video out/cityscape.mp4
	@echo "the cityscape is in out/cityscape/ and out/cityscape.mp4"

build:
	$(CARGO) build --release --workspace --locked

test-bins:
	$(CARGO) build --profile test --workspace --bins --locked

test: tools postgres chromium lint manifests unit scenes-check openapi-check client-tests e2e

# The real services the tests run against (no mocks): an S3-compatible
# object store (s3s-fs, built from crates.io into the project-local .tools/;
# 0.15+ needs a newer rustc than 1.95, hence the pin) and PostgreSQL (Debian's
# package, only where no initdb is found; the package also creates and starts
# a system cluster on port 5432, which the tests leave alone: they start
# their own clusters on free loopback ports through deploy/local/services.py).
S3S_FS_VERSION := 0.14.1
TOOLS := $(CURDIR)/.tools
SERVICES := $(PYTHON) deploy/local/services.py
tools: $(TOOLS)/bin/s3s-fs

$(TOOLS)/bin/s3s-fs:
	$(CARGO) install s3s-fs --version $(S3S_FS_VERSION) --locked --features binary --root $(TOOLS)

postgres:
	@if $(SERVICES) pg-bindir >/dev/null; then :; else \
		echo "no PostgreSQL server binaries (initdb) found: installing Debian's postgresql"; \
		apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y postgresql; \
	fi

# Debian's Chromium for the dashboard's browser tests (tests/test_dashboard.py,
# driven by Playwright through executable_path: no browser is downloaded),
# only where no chromium is found.
chromium:
	@if command -v chromium >/dev/null; then :; else \
		echo "no chromium found: installing Debian's chromium"; \
		apt-get update && DEBIAN_FRONTEND=noninteractive apt-get install -y chromium; \
	fi

PYTHON_SOURCES := client tests scenes deploy renderer/benches coordinator/benches
lint: venv
	$(CARGO) fmt --all --check
	$(VENV)/bin/black --check --quiet --config client/pyproject.toml $(PYTHON_SOURCES)
	$(CARGO) clippy --workspace --all-targets --locked -- -D warnings

# Rust tests find the services in DUSK_TEST_POSTGRES, DUSK_TEST_S3_ENDPOINT,
# DUSK_TEST_S3_BUCKET and AWS_*; with DUSK_REQUIRE_SERVICES=1 a test that
# needs one must fail, not skip, when it is missing.
unit: tools postgres
	DUSK_REQUIRE_SERVICES=1 $(SERVICES) run --postgres --s3 -- $(CARGO) test --workspace --locked

# Generated scenes and meshes must match their generators.
scenes-check: venv
	$(PYTHON) scenes/tools/sample_scenes.py --check
	$(PYTHON) scenes/tools/cityscape_assets.py --check
	$(VENV)/bin/dusk scene scenes/cityscape.py | cmp - scenes/cityscape.json || \
		(echo "scenes/cityscape.json is out of date: run $(VENV)/bin/dusk scene scenes/cityscape.py -o scenes/cityscape.json" >&2; exit 1)
	$(VENV)/bin/dusk scene scenes/cityscape.py --param look=seed | cmp - scenes/cityscape_seed.json || \
		(echo "scenes/cityscape_seed.json is out of date: run $(VENV)/bin/dusk scene scenes/cityscape.py --param look=seed -o scenes/cityscape_seed.json" >&2; exit 1)

# The API's OpenAPI 3.1 document (coordinator/openapi.json), generated from
# the routes' attributes by `dusk-coordinator openapi` (the same document
# GET /v1/openapi.json serves): `make openapi` writes it, `openapi-check`
# (in make test) fails when the committed one is stale. tests/test_openapi.py
# (in e2e) runs schemathesis with it against a live coordinator.
OPENAPI := coordinator/openapi.json
openapi: test-bins
	$(E2E_BIN)/dusk-coordinator openapi > $(OPENAPI).tmp && mv $(OPENAPI).tmp $(OPENAPI)

openapi-check: test-bins
	$(E2E_BIN)/dusk-coordinator openapi | cmp - $(OPENAPI) || \
		(echo "$(OPENAPI) is out of date: run make openapi" >&2; exit 1)

# The Python client's unit tests (a faked coordinator).
client-tests: venv
	$(VENV_PY) -m pytest -q client/tests

# End-to-end tests in tests/ (pytest, real processes). They start their own
# PostgreSQL and S3 servers (tests/conftest.py, through deploy/local/services.py),
# since some kill and restart them; DUSK_REQUIRE_SERVICES=1 makes a missing
# server a failure instead of a skip. The tests marked infra (PostgreSQL
# restarted, S3 down, under a running farm of replicas) run in test-infra.
e2e: venv test-bins tools postgres chromium
	DUSK_REQUIRE_SERVICES=1 DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) -m pytest -q -m "not infra" tests

# Screenshots of every dashboard page, light and dark, from a real render of
# sample scenes on a local farm (tests/dashboard_shots.py), into
# docs/dashboard/ (committed, linked from README.md). Not in make test,
# which never writes into the tree.
dashboard-shots: venv test-bins chromium
	DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) tests/dashboard_shots.py --out docs/dashboard

test-infra: venv test-bins tools postgres
	DUSK_REQUIRE_SERVICES=1 DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) -m pytest -q -m infra tests

# The farm on three hosts with a network in between (tests/test_multihost.py,
# also in test-infra): network namespaces joined by a bridge, a host's link
# down past its leases, latency and dropped connections through a user-space
# proxy (no netem here). Needs root and iproute2's ip; skips without them.
.PHONY: test-multihost
test-multihost: venv test-bins tools postgres
	DUSK_REQUIRE_SERVICES=1 DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) -m pytest -q tests/test_multihost.py

# The chaos soak (tests/soak/soak.py; not in make test): ROUNDS rounds of
# tiled animations, alternately on the embedded SQLite store and on
# PostgreSQL with 2 coordinator replicas, each round killing coordinators
# and workers at random (SIGKILL, then started again), restarting
# PostgreSQL (its rounds) and filling the data disk (a small tmpfs: needs
# root, else skipped) under it, then checking the frames against a local
# render, every acceptance record and every acknowledged job. About a
# minute a round here; figures in RELIABILITY.md, "Chaos soak".
ROUNDS ?= 4
SOAK_FLAGS ?=
.PHONY: soak
soak: venv test-bins postgres
	DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) tests/soak/soak.py --rounds $(ROUNDS) $(SOAK_FLAGS)

# A worker of the previous release against the current coordinator and
# client (tests/test_compat.py): tests/compat/build_old_worker.sh builds
# dusk-worker of COMPAT_COMMIT once, in a git worktree under .tools/compat/
# (about 7 minutes here; later runs reuse the binary and the target folder),
# then the test runs it beside a current worker with --tags. Not in make
# test: there (no DUSK_OLD_WORKER) the test skips.
COMPAT_COMMIT := aee46dd
.PHONY: test-compat
test-compat: venv test-bins
	old=$$(tests/compat/build_old_worker.sh $(COMPAT_COMMIT)) && \
		DUSK_OLD_WORKER=$$old DUSK_BIN=$(CURDIR)/$(E2E_BIN) $(VENV_PY) -m pytest -q tests/test_compat.py

# The Kubernetes deployment (deploy/kubernetes/, its README.md). `manifests`
# (in make test, seconds): the committed renders of the Helm chart against
# the Kubernetes schemas (kubernetes-validate) and KEDA's CRDs, fresh with the
# chart's sources, and the Dockerfile linted (hadolint); no Helm needed.
# `deploy-check`: builds Helm from the Go module proxy into .tools/ (once,
# minutes), re-renders the chart with its defaults and each example into
# deploy/kubernetes/rendered/, re-copies the KEDA CRDs (Go module
# github.com/kedacore/keda/v2) into deploy/kubernetes/schemas/, fails if any
# committed file was stale (they are rewritten: review and commit), then runs
# the same checks.
HELM_VERSION := v4.3.2
HELM := $(TOOLS)/helm-$(HELM_VERSION)/helm
GO ?= go
.PHONY: manifests deploy-check

# (e2e runs the file again, with its test of KEDA's SQL on a real PostgreSQL.)
manifests: venv
	$(VENV_PY) -m pytest -q tests/test_manifests.py -k "not real_schema"

deploy-check: $(HELM) venv
	$(PYTHON) deploy/kubernetes/render.py --helm $(HELM) --go $(GO)
	$(VENV_PY) -m pytest -q tests/test_manifests.py

$(HELM):
	GOBIN=$(dir $(HELM)) $(GO) install helm.sh/helm/v4/cmd/helm@$(HELM_VERSION)

venv: $(VENV)/.installed

$(VENV)/.installed: requirements-dev.txt client/pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet -r requirements-dev.txt
	$(VENV)/bin/pip install --quiet -e client
	touch $@

# Benchmarks are measurements, not tests: run them by hand and record the
# figures in BENCHMARKS.md.
bench:
	$(CARGO) bench -p dusk-renderer --bench render

# The farm: its overhead against a plain local animation (1×2 and 2×1
# workers, on the embedded stack and on PostgreSQL + S3 with 1 and 2
# replicas), and the coordinator alone under many simulated workers.
bench-farm: build venv tools postgres
	$(VENV_PY) coordinator/benches/farm_overhead.py --rounds 3 --postgres-s3
	$(CARGO) bench -p dusk-coordinator --bench load --locked -- --workers 32 --tasks 2000

# Health and worker routes during a 60 s flood of 6,000 half-open
# connections against a coordinator allowed 4,096 descriptors.
bench-flood: test-bins venv
	DUSK_BIN=$(CURDIR)/target/debug $(VENV_PY) coordinator/benches/flood.py --seconds 60

# The coordinator alone on each stack, side by side: SQLite + data folder,
# PostgreSQL (1 replica) + data folder, PostgreSQL + S3 with 1 and 2
# replicas; 4 and 32 simulated workers; 3 alternating rounds, medians.
# PostgreSQL and S3 are started for it (deploy/local/services.py).
bench-store: venv tools postgres
	$(VENV_PY) coordinator/benches/load_matrix.py --rounds 3

# Fuzzing (fuzz/README.md): `make fuzz` builds the cargo-fuzz targets in
# fuzz/fuzz_targets/ on the installed nightly toolchain (cargo-fuzz itself
# is built from crates.io into .tools/, like s3s-fs), then runs each for
# FUZZ_SECONDS from its committed seeds and regression inputs; new inputs
# go to fuzz/corpus/<target>/, crashes to fuzz/artifacts/<target>/ (both
# git-ignored). Not in make test, which replays the committed inputs on
# stable (coordinator/tests/fuzz_corpora.rs). RELIABILITY.md, "Fuzzing",
# has what the runs found.
CARGO_FUZZ_VERSION := 0.13.2
CARGO_FUZZ := PATH="$(TOOLS)/bin:$$PATH" $(CARGO) +nightly fuzz
FUZZ_SECONDS ?= 30
FUZZ_TARGETS := scene obj frame_list tile submission query_and_path
# The longest input each target is given: a trimmed scene or OBJ file, a
# frame list of hundreds of parts (a requeue body may be 64 KiB), a tile
# of up to a few KiB, a job body, a request line.
FUZZ_MAX_LEN_scene := 16384
FUZZ_MAX_LEN_obj := 16384
FUZZ_MAX_LEN_frame_list := 4096
FUZZ_MAX_LEN_tile := 8192
FUZZ_MAX_LEN_submission := 16384
FUZZ_MAX_LEN_query_and_path := 512
FUZZ_FLAGS = -max_total_time=$(FUZZ_SECONDS) -rss_limit_mb=2048 -timeout=10 -print_final_stats=1
FUZZ_RUNS := $(addprefix fuzz-,$(FUZZ_TARGETS))
.PHONY: $(FUZZ_RUNS)

fuzz: $(FUZZ_RUNS)

fuzz-build: $(TOOLS)/bin/cargo-fuzz
	$(CARGO_FUZZ) build

$(FUZZ_RUNS): fuzz-%: fuzz-build
	@mkdir -p fuzz/corpus/$*
	$(CARGO_FUZZ) run $* fuzz/corpus/$* fuzz/seeds/$* $(wildcard fuzz/regressions/$*) -- \
		-max_len=$(FUZZ_MAX_LEN_$*) $(FUZZ_FLAGS)

$(TOOLS)/bin/cargo-fuzz:
	$(CARGO) install cargo-fuzz --version $(CARGO_FUZZ_VERSION) --locked --root $(TOOLS)

# Every seed figure rendered by dusk, lit as the seed lit them (the sun at
# 17:00 with fog: scenes/gallery_*.json), for docs/gallery.md. Then the
# cityscape's two looks side by side (issue 19): frames 0, 300 and 450
# (16:30, 17:30, 18:00) of cityscape_seed.json and cityscape.json (the
# physical look) at LOOK_SIZE, one animation of 3 frames a look (the scene
# is prepared once), renamed look_LOOK_HHMM.png.
GALLERY := docs/gallery
CITYSCAPE_GALLERY_FRAME := 150
LOOK_FRAMES := 0:1630 300:1730 450:1800
LOOK_SIZE := 512x512
gallery: build
	@mkdir -p $(GALLERY)/keyframes
	@for s in reflections refractions glossy; do \
		$(RELEASE_BIN)/dusk-render scenes/gallery_$$s.json -o $(GALLERY)/$$s.png --quiet || exit 1; \
	done
	$(RELEASE_BIN)/dusk-render scenes/gallery_aa.json -o $(GALLERY)/aa_off.png --aa 1 --quiet
	$(RELEASE_BIN)/dusk-render scenes/gallery_aa.json -o $(GALLERY)/aa_on.png --quiet
	$(RELEASE_BIN)/dusk-render scenes/gallery_dof.json -o $(GALLERY)/dof_off.png --set camera.blurAmount=0 --quiet
	$(RELEASE_BIN)/dusk-render scenes/gallery_dof.json -o $(GALLERY)/dof_on.png --quiet
	@for t in 12 13 14 15 16 17 18; do \
		$(RELEASE_BIN)/dusk-render scenes/sky_day.json -o $(GALLERY)/sky_$$t.png --time $$t --size 256x144 --quiet || exit 1; \
	done
	$(RELEASE_BIN)/dusk-render animate scenes/gallery_keyframes.json --out $(GALLERY)/keyframes/%04d.png --frames 0-19x2 --quiet
	$(RELEASE_BIN)/dusk-render scenes/fog.json -o $(GALLERY)/fog_off.png --set sky.fog=false --quiet
	$(RELEASE_BIN)/dusk-render scenes/fog.json -o $(GALLERY)/fog_on.png --quiet
	$(RELEASE_BIN)/dusk-render scenes/gallery_phong.json -o $(GALLERY)/phong.png --quiet
	$(RELEASE_BIN)/dusk-render animate scenes/cityscape.json --out $(GALLERY)/cityscape_%04d.png --frames $(CITYSCAPE_GALLERY_FRAME) --quiet
	@for pair in seed:cityscape_seed physical:cityscape; do \
		look=$${pair%%:*}; scene=scenes/$${pair##*:}.json; \
		frames=$$(for ft in $(LOOK_FRAMES); do printf '%s,' $${ft%%:*}; done); \
		$(RELEASE_BIN)/dusk-render animate $$scene --out $(GALLERY)/look_$${look}_%04d.png \
			--frames $${frames%,} --size $(LOOK_SIZE) --quiet || exit 1; \
		for ft in $(LOOK_FRAMES); do \
			mv $(GALLERY)/look_$${look}_$$(printf %04d $${ft%%:*}).png $(GALLERY)/look_$${look}_$${ft##*:}.png || exit 1; \
		done; \
		echo "rendered the $$look look of the cityscape ($$scene) at $(LOOK_SIZE) -> $(GALLERY)/look_$${look}_*.png"; \
	done
	@echo "gallery images are in $(GALLERY)/ (shown by docs/gallery.md)"

# dusk against Embree on the same 1M-triangle mesh and rays, side by side.
bench-embree: venv
	$(VENV_PY) renderer/benches/embree_compare.py $(CURDIR)/out/raycast --dusk --rounds 3 --runs 3

# The cityscape against the aee46dd build (before issue 17), side by side:
# seconds a frame, projected animation, true error of a crop, 8-bit
# difference (BENCHMARKS.md, "The cityscape in 30 minutes").
bench-cityscape: build venv
	$(VENV_PY) renderer/benches/cityscape_bench.py --rounds 2

# The cityscape's two looks side by side at 1024x1024, with the physical
# look's parts each left out in turn (BENCHMARKS.md, "The physical look").
bench-looks: build venv
	$(VENV_PY) renderer/benches/looks_bench.py --rounds 3

# The cityscape's crop error, adaptive settings against aee46dd (ACCURACY.md).
accuracy-cityscape: build venv
	$(VENV_PY) renderer/benches/cityscape_crops.py --frames 0,150,300,450 \
		default= passes3-12="render.minPasses=3;render.maxPasses=12"

# Error against run time of the sky integrators (ACCURACY.md).
sky-convergence: build venv
	$(RELEASE_BIN)/dusk-render sky-convergence --csv out/sky_convergence.csv
	$(VENV_PY) renderer/benches/plot_convergence.py out/sky_convergence.csv docs/accuracy/sky_convergence.png

# Error against samples and time for the glossy and depth-of-field scenes.
convergence: build venv
	@mkdir -p out
	$(RELEASE_BIN)/dusk-render convergence scenes/glossy.json --csv out/convergence_glossy.csv
	$(RELEASE_BIN)/dusk-render convergence scenes/dof.json --csv out/convergence_dof.csv
	$(VENV_PY) renderer/benches/plot_sample_convergence.py docs/accuracy/sample_convergence.png out/convergence_glossy.csv out/convergence_dof.csv

# Adaptive sampling against fixed pass counts: the cityscape at 256×256,
# frames 150 and 450, against a 6×6 × 8-pass reference of another seed
# (ACCURACY.md "Adaptive sampling"; a few minutes a frame on 2 cores).
ADAPTIVE_STUDY := --size 256x256 --targets 0.1,0.05,0.02,0.01 --aa 2,3 --fixed-passes 6 \
	--adaptive 3x2-8,2x2-8,2x2-12,2x3-12 --reference 6x8
accuracy-adaptive: build venv
	@mkdir -p out
	@for f in 150 450; do \
		$(RELEASE_BIN)/dusk-render convergence scenes/cityscape.json --frame $$f $(ADAPTIVE_STUDY) \
			--csv out/accuracy_adaptive_$$f.csv || exit 1; \
	done
	$(VENV_PY) renderer/benches/plot_adaptive.py docs/accuracy/adaptive.png out/accuracy_adaptive_150.csv out/accuracy_adaptive_450.csv

# Seed figure 6: the empty sky from 12:00 to 18:00, one frame an hour.
sky-strip: build
	@mkdir -p $(DEMO_OUT)
	@for t in 12 13 14 15 16 17 18; do \
		$(RELEASE_BIN)/dusk-render scenes/sky_day.json -o $(DEMO_OUT)/sky_$$t.png --time $$t --quiet || exit 1; \
	done
	@echo "rendered the sky strip, 12:00 to 18:00 -> $(DEMO_OUT)/sky_12.png ... sky_18.png"

clean:
	$(CARGO) clean
	rm -rf out
