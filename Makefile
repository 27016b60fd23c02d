# Two commands set everything up on a fresh machine: `make book` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

# The locked environment: every package at an exact version with its hashes, compiled
# for Python 3.11 from pyproject.toml's dependencies + extras book,test,lab and from
# requirements/tools.in (pip, and the setuptools that builds robsat_lib) by `make lock`,
# which uses pip-tools $(PIP_TOOLS_VERSION) (pip-compile) under pip $(LOCK_PIP_VERSION).
# `make test LOCK=` installs from pyproject.toml's version ranges instead.
LOCK ?= requirements/lock.txt
LOCK_INPUTS       := pyproject.toml requirements/tools.in
LOCK_PYTHON       := 3.11
PIP_TOOLS_VERSION := 7.6.2
LOCK_PIP_VERSION  := 26.3.1
LOCK_VENV         := .venv-lock
LOCK_FLAGS := --generate-hashes --allow-unsafe --strip-extras --extra book --extra test --extra lab \
	--no-emit-index-url --no-emit-find-links --no-emit-trusted-host
LOCK_ARGS ?=

.PHONY: book test unit notebooks browser lab voila classroom atlas bench clean vendor chromium lock

# (Re)create the virtual environment when the lock or pyproject.toml changes: the exact
# versions of the lock (hashes checked), then robsat_lib itself, editable, without
# dependencies and built by the lock's setuptools.
$(STAMP): pyproject.toml $(LOCK)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
ifeq ($(strip $(LOCK)),)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[book,test,lab]"
else
	@$(PY) -c 'import sys; v = "%d.%d" % sys.version_info[:2]; v == "$(LOCK_PYTHON)" or print( \
		f"warning: $(LOCK) was compiled for Python $(LOCK_PYTHON), $(VENV) has Python {v}; if the " \
		"install fails, use PYTHON=python$(LOCK_PYTHON), or `make ... LOCK=` for pyproject.toml\x27s ranges")'
	$(PY) -m pip install -q --require-hashes -r $(LOCK)
	$(PY) -m pip install -q --no-deps --no-build-isolation -e .
endif
	touch $(STAMP)

# Refresh the lock from pyproject.toml, keeping every pin that still satisfies it.
# Upgrade with `make lock LOCK_ARGS=--upgrade` (everything) or
# `make lock LOCK_ARGS="--upgrade-package numpy"`; then `make test`.
lock:
	@test -x $(LOCK_VENV)/bin/pip-compile || { $(PYTHON) -m venv $(LOCK_VENV) && \
		$(LOCK_VENV)/bin/python -m pip install -q pip==$(LOCK_PIP_VERSION) pip-tools==$(PIP_TOOLS_VERSION); }
	@$(LOCK_VENV)/bin/python -c 'import sys; v = "%d.%d" % sys.version_info[:2]; v == "$(LOCK_PYTHON)" or \
		sys.exit(f"make lock: $(LOCK_VENV) has Python {v}, the lock is for $(LOCK_PYTHON): rm -r $(LOCK_VENV); make lock PYTHON=python$(LOCK_PYTHON)")'
	CUSTOM_COMPILE_COMMAND="make lock  (pip-tools $(PIP_TOOLS_VERSION), pip $(LOCK_PIP_VERSION); flags in the Makefile)" \
		$(LOCK_VENV)/bin/pip-compile $(LOCK_FLAGS) $(LOCK_ARGS) -o $(LOCK) $(LOCK_INPUTS)

# JavaScript the offline book needs, from npm into _static/ (never a CDN), and the Font Awesome
# of the lab's Voilà page (make voila) into its template's static/ directory.
vendor: _static/.vendored
_static/.vendored: package.json package-lock.json scripts/vendor_js.sh
	bash scripts/vendor_js.sh
	touch $@

# A clean build every time: Sphinx re-reads only changed pages, so an incremental
# build would hide the warnings (-W) of the others, and cached notebook outputs
# would not notice a change in robsat_lib.
# Then no page may show a traceback or an error output, nor the build hold a failed
# notebook's reports/*.err.log (a scan of the HTML, no browser: tests/test_browser.py).
book: $(STAMP) vendor
	rm -rf _build
	$(VENV)/bin/jupyter-book build . -W -n --keep-going
	$(PY) -m pytest -q -p no:cacheprovider tests/test_browser.py -k test_no_page_shows_a_failure

unit: $(STAMP)
	$(PY) -m pytest -q -n 2 tests --ignore=tests/test_browser.py --ignore=tests/test_browser_lab.py

notebooks: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadscope --nbval-lax --nbval-current-env book/

# The browser test drives Debian's chromium through Playwright (which cannot
# download its own browsers here); it needs the built book.
chromium:
	command -v chromium >/dev/null || (apt-get update && apt-get install -y chromium)

browser: $(STAMP) chromium book
	ROBSAT_BROWSER=1 $(PY) -m pytest -q tests/test_browser.py tests/test_browser_lab.py

# Unit tests and every notebook under nbval; the browser tests need a built book (make browser).
test: $(STAMP)
	$(PY) -m pytest -q -n 2 --dist loadscope tests book/ --nbval-lax --nbval-current-env \
		--ignore=tests/test_browser.py --ignore=tests/test_browser_lab.py

# The lab chapter in JupyterLab on localhost; the URL it prints carries the access token.
# Extra flags for JupyterLab, e.g. `make lab LAB_ARGS=--allow-root` inside a container run as root.
LAB_ARGS ?=
lab: $(STAMP)
	$(VENV)/bin/jupyter lab book/lab.ipynb --ServerApp.ip=127.0.0.1 --ServerApp.root_dir=$(CURDIR) $(LAB_ARGS)

# The lab alone (classroom/lab_app.ipynb: no demo cells, no twin) as a page for one person:
# http://127.0.0.1:$(VOILA_PORT)/. Voilà reads classroom/voila.py: two kernels kept pre-heated
# (the page opens on a kernel that has already built the lab), idle kernels culled after 10 min,
# 127.0.0.1 only (Voilà has no authentication: reach it from elsewhere through an SSH tunnel), and
# a template that takes nothing from a CDN (Font Awesome from npm, copied by `make vendor`).
VOILA_PORT ?= 8866
voila: $(STAMP) vendor
	cd classroom && $(abspath $(VENV))/bin/voila lab_app.ipynb --port=$(VOILA_PORT)

# A JupyterHub for a class (classroom/jupyterhub_config.py: the settings a lecturer changes are
# at its top): students sign up, the lecturer authorises them at /hub/authorize, and each gets a
# server opening on the lab. JupyterHub, its authenticator and idle culler come from
# classroom/requirements.txt, the proxy from npm (classroom/package.json).
CLASSROOM_STAMP := $(VENV)/.classroom-stamp
$(CLASSROOM_STAMP): $(STAMP) classroom/requirements.txt
	$(PY) -m pip install -q -r classroom/requirements.txt
	touch $@
classroom/node_modules/.bin/configurable-http-proxy: classroom/package.json classroom/package-lock.json
	cd classroom && npm ci --no-audit --no-fund
	touch $@
classroom: $(CLASSROOM_STAMP) classroom/node_modules/.bin/configurable-http-proxy vendor
	cd classroom && ../$(VENV)/bin/jupyterhub -f jupyterhub_config.py

# The design atlas: every design the lab's controls reach (robsat_lib/lab/atlas.py), solved once
# into .cache/atlas (or $ROBSAT_ATLAS) by ATLAS_WORKERS processes; the lab then reads a design move
# from disk instead of solving it. An interrupted run resumes where it stopped, and a change of the
# design code starts a new atlas. On a dask cluster: `.venv/bin/python -m robsat_lib.lab.atlas --scheduler
# tcp://HOST:8786`. The book needs only the twin's part, which its lab chapter builds itself.
ATLAS_WORKERS ?= 2
atlas: $(STAMP)
	$(PY) -m robsat_lib.lab.atlas --workers $(ATLAS_WORKERS)

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

clean:
	rm -rf _build .pytest_cache
