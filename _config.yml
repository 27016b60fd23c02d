# Jupyter Book 1 configuration (https://jupyterbook.org/en/stable/customize/config.html).
# Only what differs from the defaults.  Build with `make book` (jupyter-book build . -W -n --keep-going).
title: Robust saturation control of an uncertain building
author: The robsat book team
copyright: "2026"
only_build_toc_files: true  # everything not listed in _toc.yml is ignored, not warned about
exclude_patterns: [_build, .venv, .venv-lock, node_modules, classroom, binder, README.md, robsat_lib, tests, benchmarks, scripts, .ci, .pytest_cache, .hypothesis, "**.ipynb_checkpoints"]

execute:
  execute_notebooks: cache  # notebooks are stored without outputs; re-run only those that changed
  timeout: 600              # seconds per cell: the LMI sweeps and the simulations are long
  # a failing cell is a warning, which -W turns into a failed build

parse:
  myst_enable_extensions: [amsmath, colon_fence, deflist, dollarmath, linkify, substitution]
  myst_dmath_allow_labels: true  # $$ ... $$ (19) keeps the paper's equation numbers

bibtex_bibfiles: [references.bib]

html:
  favicon: _static/favicon.png  # drawn by scripts/favicon.py

# Launch buttons on each notebook page: off while the URLs are empty. For a class, set
# jupyterhub_url to the hub (e.g. the one `make classroom` starts) or binderhub_url to a
# BinderHub (binder/ holds the environment), and add `repository: url:` (where the
# repository is served from), which the buttons need.
launch_buttons:
  notebook_interface: jupyterlab
  jupyterhub_url: ""
  binderhub_url: ""
  colab_url: ""
  thebe: false

sphinx:
  extra_extensions: [sphinx_proof, sphinx_exercise]  # sphinxcontrib.bibtex: added by Jupyter Book since bibtex_bibfiles is set
  local_extensions:
    offline_assets: scripts/  # loads _static/vendor/ files only where needed; warns on any remote asset
  config:
    html_show_copyright: false
    bibtex_reference_style: author_year  # "Lim et al. (2006)", not [LPM06]; Jupyter Book ignores it at top level
    # Plotly figures carry two outputs: application/vnd.plotly.v1+json for JupyterLab
    # and text/html for the book.  myst-nb warns about the first even though it picks
    # the second; an output with *no* renderable type still fails (mystnb.mime_priority).
    suppress_warnings: [mystnb.unknown_mime_type]
    # Offline book: every script the pages load is served from _static/vendor/,
    # copied there from npm by scripts/vendor_js.sh (make vendor); no CDN.
    mathjax_path: vendor/mathjax/tex-mml-chtml.js  # relative to _static/
    nb_ipywidgets_js:  # replaces myst-nb's cdnjs/jsdelivr defaults on pages with widget state
      vendor/require.js: {}
      vendor/html-manager/embed-amd.js:
        # embed-amd.js bundles base/controls/output; any other widget module would
        # be fetched from here, and the browser test fails on that request.
        data-jupyter-widgets-cdn: https://widgets-cdn.invalid/
