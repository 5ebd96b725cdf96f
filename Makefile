# smcgen front door.  Every target bootstraps its own virtual environment (.venv/).
#   make generate N=2     emit generated/n2/ (the paper case; N = 1 ... 12)
#   make test             run the whole test suite
#   make bench            derivation and generated-code benchmarks
SHELL  := /bin/bash
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
N      ?= 2

.PHONY: help venv generate test bench clean

help:
	@sed -n '2,5p' Makefile

$(STAMP): pyproject.toml
	@test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q -e '.[test]'
	@touch $@

venv: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_derive.py

clean:
	rm -rf build reports .pytest_cache
