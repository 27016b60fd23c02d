# Two commands set everything up on a fresh machine: `make book` and `make test`.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-stamp

.PHONY: book test unit notebooks browser lab voila bench clean vendor chromium

# (Re)create the virtual environment when pyproject.toml changes.
$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[book,test,lab]"
	touch $(STAMP)

# JavaScript the offline book needs, from npm into _static/ (never a CDN).
vendor: _static/.vendored
_static/.vendored: package.json package-lock.json scripts/vendor_js.sh
	bash scripts/vendor_js.sh
	touch $@

# A clean build every time: Sphinx re-reads only changed pages, so an incremental
# build would hide the warnings (-W) of the others, and cached notebook outputs
# would not notice a change in robsat_lib.
book: $(STAMP) vendor
	rm -rf _build
	$(VENV)/bin/jupyter-book build . -W -n --keep-going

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
lab: $(STAMP)
	$(VENV)/bin/jupyter lab book/lab.ipynb --ServerApp.ip=127.0.0.1 --ServerApp.root_dir=$(CURDIR)

# The lab as a stand-alone page (code hidden) for a class: http://127.0.0.1:$(VOILA_PORT)/.
# To serve a room, run e.g. `make voila VOILA_IP=0.0.0.0` on a trusted network.
VOILA_PORT ?= 8866
VOILA_IP   ?= 127.0.0.1
voila: $(STAMP)
	$(VENV)/bin/voila book/lab.ipynb --no-browser --port=$(VOILA_PORT) --Voila.ip=$(VOILA_IP)

bench: $(STAMP)
	for f in benchmarks/bench_*.py; do $(PY) $$f || exit 1; done

clean:
	rm -rf _build .pytest_cache
