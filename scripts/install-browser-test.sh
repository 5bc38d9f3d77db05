#!/usr/bin/env bash
# Installs what the headless-browser test of the game page needs (crates/cli/tests/it/browser.rs, issue 8):
# Debian's chromium and nodejs/npm, and playwright-core (pinned in tests/browser/package.json,
# no browser download) into tests/browser/node_modules. Does nothing already present.
set -euo pipefail
cd "$(dirname "$0")/.."
have() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }
missing=()
have chromium || missing+=(chromium)
command -v node >/dev/null 2>&1 || missing+=(nodejs)
command -v npm >/dev/null 2>&1 || missing+=(npm)
if [ ${#missing[@]} -gt 0 ]; then
  sudo=""
  if [ "$(id -u)" -ne 0 ]; then sudo="sudo"; fi
  echo "installing for the browser test: ${missing[*]}" >&2
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -qq
  $sudo apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
if [ ! -d tests/browser/node_modules/playwright-core ]; then
  (cd tests/browser && npm ci --no-audit --no-fund --loglevel=error)
fi
