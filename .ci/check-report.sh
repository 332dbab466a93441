#!/usr/bin/env bash
# Renders the demo's report in headless Chromium (Debian's package, installed when missing),
# checks that every figure loaded (the page's own script marks the result in the DOM) and
# saves a screenshot to target/report-check/screenshot.png.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v chromium >/dev/null 2>&1; then
  echo "== installing chromium (Debian package)"
  apt-get update -qq >/dev/null
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
fi
out=target/report-check
rm -rf "$out" && mkdir -p "$out"
cargo run --release -q -- demo --quick --out "$out/demo" >"$out/demo.log" 2>&1 || { cat "$out/demo.log"; exit 1; }
flags=(--headless --no-sandbox --disable-gpu --disable-background-networking --disable-component-update --disable-sync --no-first-run --virtual-time-budget=10000)
page="file://$PWD/$out/demo/report.html"
chromium "${flags[@]}" --user-data-dir="$(mktemp -d)" --dump-dom "$page" >"$out/dom.html" 2>"$out/chromium.log"
status=$(grep -o 'id="status"[^>]*' "$out/dom.html" || true)
echo "report: $status"
case "$status" in
  *'data-figures="ok"'*) ;;
  *) echo "report check failed: not every figure loaded"; exit 1 ;;
esac
chromium "${flags[@]}" --user-data-dir="$(mktemp -d)" --window-size=1100,3000 --screenshot="$PWD/$out/screenshot.png" "$page" >>"$out/chromium.log" 2>&1
test -s "$out/screenshot.png" && echo "screenshot: $out/screenshot.png"
