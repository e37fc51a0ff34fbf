#!/usr/bin/env bash
# Render a report.html in headless Chromium with every network request refused, and save
# a full-page screenshot to look at:
#
#   bash tests/render_report.sh results/robustness/report.html /tmp/report.png [HEIGHT_PX]
#
# Needs Debian's `chromium` package (apt-get install chromium). The report is one
# self-contained file (figures inlined as data: URIs, no script, no external reference),
# so it must look complete here. JavaScript: the page has no script, and its
# Content-Security-Policy (default-src 'none') forbids any from running or loading, so it
# renders as it would with JavaScript off. (Chromium's --blink-settings=scriptEnabled=false
# also stops its own headless screenshot from being taken, so it is not used here.)
# Exit code: 1 when the page has a script or an external reference, chromium's otherwise,
# 2 for bad usage.
set -euo pipefail
if [[ $# -lt 2 ]]; then
    echo "usage: $0 REPORT_HTML SCREENSHOT_PNG [HEIGHT_PX]" >&2
    exit 2
fi
report=$(realpath "$1")
shot=$(realpath -m "$2")
height=${3:-9000}
chromium=$(command -v chromium || command -v chromium-browser || true)
if [[ -z "$chromium" ]]; then
    echo "chromium is not installed (apt-get install chromium)" >&2
    exit 2
fi
if grep -qiP '<script|\bsrc="(?!data:)|\bhref=|url\(' "$report"; then
    echo "$report is not self-contained: it has a script or an external reference" >&2
    exit 1
fi
profile=$(mktemp -d)
trap 'rm -rf "$profile"' EXIT
"$chromium" --headless --no-sandbox --disable-gpu --hide-scrollbars \
    --user-data-dir="$profile" \
    --disable-background-networking --disable-component-update --disable-sync \
    --no-first-run --no-default-browser-check \
    --host-resolver-rules="MAP * ~NOTFOUND" --proxy-server="127.0.0.1:9" \
    --window-size=1300,"$height" --screenshot="$shot" "file://$report" 2>/dev/null
echo "wrote $shot"
