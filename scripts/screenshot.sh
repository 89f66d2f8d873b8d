#!/usr/bin/env bash
# Regenerates the pictures in docs/img/ that show animations and reports:
#   animate-jansen.svg  the animated SVG of examples/jansen.json (linksmith animate)
#   animate-jansen.gif  the same as a GIF
#   animate-jansen.png  a screenshot of the animated SVG 2.6 s in
#   report-demo.png     a screenshot of the demo synthesis report
#   eval-grid-demo.png  a screenshot of the demo evaluation report (table and grid)
# Screenshots come from headless Chromium (Debian: apt-get install -y chromium). The
# report data are synthetic (linksmith_viz::demo).
#
# Usage: scripts/screenshot.sh        (from anywhere; honours CARGO_TARGET_DIR)
set -euo pipefail
cd "$(dirname "$0")/.."

browser=$(command -v chromium || command -v chromium-browser || true)
if [ -z "$browser" ]; then
    echo "error: needs chromium (Debian: apt-get install -y chromium)" >&2
    exit 1
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

cargo build -q --bin linksmith
cargo run -q -p linksmith-viz --example demo -- "$work"
linksmith="${CARGO_TARGET_DIR:-target}/debug/linksmith"

mkdir -p docs/img
"$linksmith" animate examples/jansen.json --out docs/img/animate-jansen.svg --frames 120 --duration 4
"$linksmith" animate examples/jansen.json --out docs/img/animate-jansen.gif --frames 48 --width 320 --duration 4

# shot OUT.png WIDTH,HEIGHT FILE: a screenshot after 2.6 s of (virtual) time, so SMIL
# animations are caught mid-way.
shot() {
    local profile
    profile=$(mktemp -d -p "$work")
    "$browser" --headless --no-sandbox --disable-gpu --disable-quic --no-first-run \
        --disable-background-networking --disable-component-update --disable-sync \
        --user-data-dir="$profile" --hide-scrollbars --virtual-time-budget=2600 \
        --screenshot="$1" --window-size="$2" "file://$(realpath "$3")" 2>/dev/null
}

# The SVG's own size: width 640, height from its attribute.
height=$(grep -o 'height="[0-9.]*"' docs/img/animate-jansen.svg | head -1 | grep -o '[0-9.]*')
shot docs/img/animate-jansen.png "640,$(printf '%.0f' "$height")" docs/img/animate-jansen.svg
shot docs/img/report-demo.png 1200,3120 "$work/report-demo.html"
shot docs/img/eval-grid-demo.png 1200,1740 "$work/eval-demo.html"
ls -l docs/img/animate-jansen.* docs/img/report-demo.png docs/img/eval-grid-demo.png
