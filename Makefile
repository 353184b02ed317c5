# roughgen: every target sets up (or reuses) .venv and, as root, the Cortex-M4 toolchain and QEMU.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed-$(shell sha256sum pyproject.toml | cut -c1-12)
CROSS_PKGS := gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm
UV_VERSION := 0.13.15

.PHONY: demo test generate build build-host build-m4 deploy bench lint format test-update toolchain env clean

env: $(STAMP)

# uv installs the same packages as pip in a third of the time (parallel downloads, unpacking and
# byte-compiling); where it cannot be installed, pip does the work
$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@echo "installing Python dependencies into $(VENV) ..."
	@{ $(BIN)/pip install -q uv==$(UV_VERSION) >/dev/null 2>&1 \
	    && $(BIN)/uv pip install -q --python $(BIN)/python --compile-bytecode -e '.[dev]'; } \
	  || { echo "uv $(UV_VERSION) could not install them: installing with pip (slower)"; \
	       $(BIN)/pip install -q --upgrade pip && $(BIN)/pip install -q -e '.[dev]'; }
	@rm -f $(VENV)/.installed-*
	@touch $@

toolchain:
	@if command -v arm-none-eabi-gcc >/dev/null && command -v qemu-system-arm >/dev/null \
	    && test -f /usr/lib/arm-none-eabi/newlib/libc.a -o -d /usr/lib/arm-none-eabi/lib; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	  echo "installing $(CROSS_PKGS) ..."; \
	  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $(CROSS_PKGS) >/dev/null \
	    || echo "warning: could not install $(CROSS_PKGS): Cortex-M4 and QEMU tests will be skipped"; \
	else \
	  echo "note: arm-none-eabi-gcc or qemu-system-arm missing and not root: Cortex-M4 and QEMU tests will be skipped"; \
	fi

# when make began (read once, before any prerequisite is made): the report gives the demo's duration
STARTED := $(shell date +%s)

demo: env toolchain
	$(BIN)/roughgen generate
	@$(MAKE) --no-print-directory build
	$(BIN)/roughgen run-target sixtrack --vectors 20
	$(BIN)/roughgen run-target rover --vectors 20
	$(BIN)/roughgen run-target biped --vectors 20
	$(BIN)/roughgen run-target biped --function step_adjust --vectors 20
	$(BIN)/roughgen bench --quick
	$(BIN)/roughgen sim all
	$(BIN)/roughgen sweep rover-rollover
	$(BIN)/roughgen report --started $(STARTED)

# the libraries most tests load are built first, on every core, so that the test workers do not each
# compile them; then the suite runs in one worker per core, each test file on one worker
test: env toolchain
	@$(MAKE) --no-print-directory -j2 build-host $(if $(shell command -v arm-none-eabi-gcc),build-m4)
	$(BIN)/pytest -q -n auto --dist loadfile

generate: env
	$(BIN)/roughgen generate

# the two targets side by side: each build's longest source (the biped's QP) leaves a core idle at its end
build: env
	@$(MAKE) --no-print-directory -j2 build-host build-m4

build-host: env
	$(BIN)/roughgen build --target host --precision double

build-m4: env
	$(BIN)/roughgen build --target cortex-m4 --precision single

deploy: env
	$(BIN)/roughgen deploy sixtrack --target cortex-m4 --out out/deploy/sixtrack/project

bench: env
	$(BIN)/roughgen bench

lint: env
	$(BIN)/lint-imports --no-cache
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/mypy

format: env
	$(BIN)/ruff format .
	$(BIN)/ruff check --fix .

test-update: env
	$(BIN)/roughgen generate
	ROUGHGEN_UPDATE_GOLDEN=1 $(BIN)/pytest -q tests/test_golden.py tests/test_emit_golden.py \
	  tests/test_sixtrack_report.py::test_report_section_puts_the_paper_margins_beside_the_runs

clean:
	rm -rf build out
