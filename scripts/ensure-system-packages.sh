#!/usr/bin/env bash
# What the test suite needs of the machine besides .venv (tests/machine.py): Debian's chromium (the web-viewer
# tests), tmux (the keyboard client's tests) and iproute2 (network namespaces for the multi-host tests, as root).
# Installed once if we may (root + apt); otherwise the tests that need them are skipped, saying so, and .ci/run fails.
set -euo pipefail
want=()
command -v chromium >/dev/null 2>&1 || want+=(chromium)
command -v tmux >/dev/null 2>&1 || want+=(tmux)
{ command -v ip >/dev/null 2>&1 && command -v bridge >/dev/null 2>&1; } || want+=(iproute2)
command -v nft >/dev/null 2>&1 || want+=(nftables)
[ ${#want[@]} -eq 0 ] && exit 0
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "[bootstrap] installing ${want[*]} for the tests"
    apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq "${want[@]}" >/dev/null
else
    echo "[bootstrap] ${want[*]} not found and cannot be installed here (needs root and apt); the tests that need them will be skipped" >&2
fi
