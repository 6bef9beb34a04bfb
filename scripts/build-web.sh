#!/usr/bin/env bash
# Builds the browser lab into web/dist (what `notereach serve --web web/dist` serves): installs the
# npm packages (npm ci from the lock file), copies the app (web/src/**) and the vendor files it
# imports (three.js, uPlot). No bundler: plain ES modules and an import map.
set -euo pipefail
cd "$(dirname "$0")/../web"
if [[ -f package-lock.json ]]; then
  npm ci --no-audit --no-fund --loglevel=error
else
  npm install --no-audit --no-fund --loglevel=error
fi
rm -rf dist
mkdir -p dist/vendor/three dist/vendor/uplot
cp -R src/. dist/
cp node_modules/three/build/three.module.js node_modules/three/build/three.core.js dist/vendor/three/
cp node_modules/three/LICENSE dist/vendor/three/LICENSE
sed "s#from 'three';#from './three.module.js';#" node_modules/three/examples/jsm/controls/OrbitControls.js > dist/vendor/three/OrbitControls.js
cp node_modules/uplot/dist/uPlot.esm.js node_modules/uplot/dist/uPlot.min.css dist/vendor/uplot/
cp node_modules/uplot/LICENSE dist/vendor/uplot/LICENSE
# Nothing in dist may load from another host.
if grep -rlE '(src|href)="(https?:)?//' dist --include='*.html' --include='*.css' >/dev/null; then
  echo "build-web: an external URL in dist:" >&2
  grep -rnE '(src|href)="(https?:)?//' dist --include='*.html' --include='*.css' >&2
  exit 1
fi
echo "build-web: web/dist ready ($(find dist -type f | wc -l) files)" >&2
