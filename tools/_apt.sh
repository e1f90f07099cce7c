# Sourced by the install_*.sh scripts: apt_install NAME PKG... installs Debian packages with apt
# when it can (root, or passwordless sudo); otherwise says what to install. Never fails the build.
apt_install() {
    local name=$1
    shift
    if ! command -v apt-get >/dev/null 2>&1; then
        echo "$name: no apt-get here; install $* for the tests" >&2
        return 0
    fi
    local SUDO=""
    if [ "$(id -u)" != "0" ]; then
        if sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
            echo "$name: run as root or: sudo apt-get install -y $*" >&2
            return 0
        fi
    fi
    echo "$name: apt-get install $*"
    if ! $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null; then
        $SUDO apt-get update -qq || true
        $SUDO env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends "$@" >/dev/null \
            || echo "$name: apt-get install failed; the tests that need $* will fail" >&2
    fi
    return 0
}
