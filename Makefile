# redctl: two commands on a fresh machine (python3, pip, make): `make demo` and `make test`.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python

.PHONY: demo test bench lint clean

$(VENV)/.stamp-base: pyproject.toml setup.py $(wildcard controller/*.pyx controller/methods/*/*.pyx controller/methods/*.pxi controller/methods/*/*.pxi controller/collision/*.pyx)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e .
	touch $@

$(VENV)/.stamp-test: pyproject.toml setup.py $(wildcard controller/*.pyx controller/methods/*/*.pyx controller/methods/*.pxi controller/methods/*/*.pxi controller/collision/*.pyx)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[test]'
	touch $@

$(VENV)/.stamp-dev: pyproject.toml setup.py $(wildcard controller/*.pyx controller/methods/*/*.pyx controller/methods/*.pxi controller/methods/*/*.pxi controller/collision/*.pyx)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e '.[dev]'
	touch $@

demo: $(VENV)/.stamp-base
	$(VENV)/bin/redctl demo --duration 10 --out out/demo

test: $(VENV)/.stamp-test
	$(PY) -m pytest -p no:cacheprovider tests

bench: $(VENV)/.stamp-dev
	$(VENV)/bin/redctl bench --cycles 2000
	$(PY) benchmarks/node_loop.py --duration 60
	$(PY) benchmarks/node_loop.py --duration 60 --circle 0.05

lint: $(VENV)/.stamp-dev
	$(VENV)/bin/ruff check controller tasks tests benchmarks

clean:
	rm -rf $(VENV) out build *.egg-info
