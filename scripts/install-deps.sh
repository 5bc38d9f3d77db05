#!/usr/bin/env bash
# Installs the system packages playsafe needs (DESIGN.md §7): OpenBLAS and the GNU Fortran
# runtime, which Clarabel's SDP support links. Does nothing when they are already present.
# Uses sudo when not run as root. Debian and Ubuntu (apt-get) only.
set -euo pipefail

have() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

gfortran_dev() {
  # The libgfortran dev package matching the system gcc (e.g. libgfortran-12-dev on Debian 12).
  local major
  major=$(gcc -dumpversion 2>/dev/null | cut -d. -f1 || true)
  echo "libgfortran-${major:-12}-dev"
}

missing=()
have libopenblas-dev || missing+=(libopenblas-dev)
fortran=$(gfortran_dev)
if ! have "$fortran" && ! have gfortran; then
  missing+=("$fortran")
fi
if [ ${#missing[@]} -eq 0 ]; then
  exit 0
fi

if ! command -v apt-get >/dev/null 2>&1; then
  echo "playsafe needs ${missing[*]} (OpenBLAS and libgfortran); install them with your package manager." >&2
  exit 1
fi
sudo=""
if [ "$(id -u)" -ne 0 ]; then
  sudo="sudo"
fi
echo "installing system packages: ${missing[*]}" >&2
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -qq
if ! $sudo apt-get install -y -qq "${missing[@]}"; then
  # Fall back to the gfortran meta-package, which brings the matching libgfortran dev package.
  $sudo apt-get install -y -qq libopenblas-dev gfortran
fi
