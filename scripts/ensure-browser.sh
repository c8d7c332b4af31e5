#!/usr/bin/env bash
# The web-viewer test needs Debian's chromium; install it once if we may (root + apt).
set -euo pipefail
command -v chromium >/dev/null 2>&1 && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "[bootstrap] installing Debian's chromium for the web-viewer test"
    apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
else
    echo "[bootstrap] chromium not found and cannot be installed here; the browser test will be skipped" >&2
fi
