#!/usr/bin/env bash
# Copy the JavaScript the built book needs from npm into _static/vendor/, so
# that no page loads anything from a CDN (see _config.yml for where each file
# is referenced).  Run by `make vendor`; _static/vendor/ is gitignored.
set -euo pipefail
cd "$(dirname "$0")/.."

if [ -f package-lock.json ]; then npm ci --no-audit --no-fund --loglevel=error
else npm install --no-audit --no-fund --loglevel=error; fi

out=_static/vendor
rm -rf "$out"
mkdir -p "$out/html-manager" "$out/plotly"

# require.js: the AMD loader that the widget manager's embed-amd.js expects.
cp node_modules/requirejs/require.js "$out/require.js"

# @jupyter-widgets/html-manager: renders saved ipywidgets state without a kernel.
# embed-amd.js bundles @jupyter-widgets/base, controls and output, which is all
# our widgets use, so it never has to fetch a module from its CDN fallback.
cp node_modules/@jupyter-widgets/html-manager/dist/embed-amd.js "$out/html-manager/"
# Its webpack build loads the Font Awesome fonts from beside the script itself.
cp node_modules/@jupyter-widgets/html-manager/dist/*.{woff2,woff,ttf,eot,svg} "$out/html-manager/"

# MathJax 3: Sphinx's default combined component (tex-mml-chtml.js) plus what it
# loads lazily at run time, relative to itself: CHTML fonts, TeX extensions
# (\require), the menu's a11y components.  The SVG output and speech rules stay out.
mj=node_modules/mathjax/es5
mkdir -p "$out/mathjax/output"
cp "$mj/tex-mml-chtml.js" "$out/mathjax/"
cp -r "$mj/input" "$mj/a11y" "$mj/ui" "$mj/adaptors" "$out/mathjax/"
cp -r "$mj/output/chtml" "$mj/output/chtml.js" "$out/mathjax/output/"

# plotly.js: must be the version the Python plotly package serialises figures for.
cp node_modules/plotly.js-dist-min/plotly.min.js "$out/plotly/plotly.min.js"
py=.venv/bin/python
if [ -x "$py" ]; then
  want=$("$py" -c "from plotly.offline import get_plotlyjs_version as v; print(v())")
  have=$(node -p "require('./node_modules/plotly.js-dist-min/package.json').version")
  if [ "$want" != "$have" ]; then
    echo "vendor_js.sh: Python plotly needs plotly.js $want but package.json pins $have" >&2
    exit 1
  fi
fi
# Font Awesome 5 for the lab's Voilà page (make voila): Voilà's lab template links it from a
# CDN; classroom/share/jupyter/voila/templates/robsat/ points at this copy instead, which Voilà
# serves from the template's static/ directory.
fa=classroom/share/jupyter/voila/templates/robsat/static/vendor/fontawesome
rm -rf "$fa"
mkdir -p "$fa/css"
cp node_modules/@fortawesome/fontawesome-free/css/{all.min.css,v4-shims.min.css} "$fa/css/"
cp -r node_modules/@fortawesome/fontawesome-free/webfonts node_modules/@fortawesome/fontawesome-free/LICENSE.txt "$fa/"
du -sh "$out" "$fa"
