#!/usr/bin/env bash
# Installs exactly the Debian packages in scripts/packages.txt (plus the lists named as arguments, e.g.
# scripts/packages-slow.txt) that are missing. Idempotent: runs apt-get (update included) only when
# something is missing.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
mapfile -t wanted < <(grep -hvE '^\s*(#|$)' "$here/packages.txt" "$@")
missing=()
for pkg in "${wanted[@]}"; do
  status="$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)"
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done
# The slower set's glTF validator is an npm package: installed when npm can reach a registry, else
# its test skips and says so.
want_validator=0
for list in "$@"; do [[ "$list" == *packages-slow.txt ]] && want_validator=1; done
install_validator() {
  if ((want_validator)) && command -v npm > /dev/null && ! npm ls -g gltf-validator > /dev/null 2>&1; then
    timeout 180 npm install -g gltf-validator > /dev/null 2>&1 || echo "setup: npm could not install gltf-validator"
  fi
}
if ((${#missing[@]} == 0)); then
  echo "setup: all ${#wanted[@]} packages present"
  install_validator
  exit 0
fi
echo "setup: installing ${#missing[@]} missing packages: ${missing[*]}"
sudo=""
[[ "$(id -u)" == 0 ]] || sudo="sudo"
export DEBIAN_FRONTEND=noninteractive
$sudo apt-get update -q
$sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
install_validator
