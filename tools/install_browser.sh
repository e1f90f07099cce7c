#!/usr/bin/env bash
# A headless browser for the report test (Debian's chromium, driven by Playwright's Python
# package with executable_path=/usr/bin/chromium: Playwright downloads nothing). Installs it
# with apt when it can (root, or passwordless sudo); otherwise says what to install.
set -u
if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
if ! command -v apt-get >/dev/null 2>&1; then
    echo "install_browser: no apt-get here; install chromium for the report test" >&2
    exit 0
fi
SUDO=""
if [ "$(id -u)" != "0" ]; then
    if sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
        echo "install_browser: run as root or: sudo apt-get install -y chromium" >&2
        exit 0
    fi
fi
echo "install_browser: apt-get install chromium"
if ! $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null; then
    $SUDO apt-get update -qq || true
    $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends chromium >/dev/null \
        || echo "install_browser: apt-get install failed; the report test will fail" >&2
fi
exit 0
