# Developer entry points. `make test` is the README's test command and the
# one CI runs; it installs what it needs first.
PYTHON ?= python3
PIP ?= $(PYTHON) -m pip

.PHONY: install test test-rust test-python lint bench

install:
	$(PIP) install --quiet -e '.[dev]'

test: install test-rust test-python

test-rust:
	cargo test --workspace --exclude spectele_py --release

test-python:
	$(PYTHON) -m pytest -q

lint: install
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(PYTHON) -m ruff check python tests benches examples
	$(PYTHON) -m ruff format --check python tests benches examples
	$(PYTHON) -m mypy

bench: install
	cargo bench -p spectral_core
	cargo bench -p haptic_loop
	$(PYTHON) benches/spectral.py
	$(PYTHON) benches/acquisition.py
	$(PYTHON) benches/haptic_jitter.py
