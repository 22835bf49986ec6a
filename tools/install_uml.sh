#!/usr/bin/env bash
# Install what tools/uml_vcan_run.sh needs: User-Mode Linux (the kernel /usr/bin/linux.uml and
# its modules, among them can.ko, can-raw.ko, can-dev.ko and vcan.ko), kmod (insmod),
# iproute2 (ip) and the packages below. Idempotent: does nothing when all are installed, and runs
# `apt-get update` only when a package is missing from apt's cache.
# Needs root (or sudo) and access to the Debian package mirror.
set -euo pipefail

# can-utils: candump/cansend, the outside CAN client of the SocketCAN tests. gcc + libc6-dev:
# uml_vcan_run.sh compiles a small preload shim that lets UML run on CPUs with large
# (AVX-512/AMX) register state.
PACKAGES=(user-mode-linux kmod iproute2 can-utils gcc libc6-dev)

# Packages not yet installed ("install ok installed" is dpkg's status for a fully installed one).
missing=()
for pkg in "${PACKAGES[@]}"; do
    status="$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)"
    [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done
if [[ ${#missing[@]} -eq 0 ]]; then
    echo "install_uml: already installed: ${PACKAGES[*]}"
    exit 0
fi

SUDO=()
if [[ "$(id -u)" -ne 0 ]]; then
    if command -v sudo >/dev/null; then
        SUDO=(sudo)
    else
        echo "install_uml: need root to run: apt-get install -y ${PACKAGES[*]}" >&2
        exit 1
    fi
fi

export DEBIAN_FRONTEND=noninteractive
# Refresh the package lists only if apt does not know a missing package yet
# (a fresh container has empty lists; a machine that ran `apt-get update` recently does not).
for pkg in "${missing[@]}"; do
    if ! apt-cache show "$pkg" >/dev/null 2>&1; then
        echo "install_uml: apt does not know $pkg yet: apt-get update"
        "${SUDO[@]}" apt-get update
        break
    fi
done
echo "install_uml: apt-get install -y ${PACKAGES[*]}  (missing: ${missing[*]})"
"${SUDO[@]}" apt-get install -y --no-install-recommends "${PACKAGES[@]}"
