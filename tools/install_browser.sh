#!/usr/bin/env bash
# A headless browser for the report test (Debian's chromium, driven by Playwright's Python
# package with executable_path=/usr/bin/chromium: Playwright downloads nothing). Installs it
# with apt when it can (root, or passwordless sudo); otherwise says what to install.
set -u
if command -v chromium >/dev/null 2>&1; then
    exit 0
fi
. "$(dirname "$0")/_apt.sh"
apt_install install_browser chromium
exit 0
