#!/usr/bin/env bash
# The system libraries husky-sim needs beyond its Python packages, checked before anything is
# installed or imported. Shared by `make setup` (so `make run` and `make test`) and `.ci/run`.
#
#   libusb-1.0-0                       `import open3d` (reading and writing .pcd / .ply clouds)
#   libegl1 libegl-mesa0 libgl1-mesa-dri libglvnd0
#                                      headless rendering (MUJOCO_GL=egl: camera, MuJoCo's renderer)
#
# Missing ones are installed with apt-get when this runs as root on Debian/Ubuntu; otherwise it
# prints the one command that installs them and exits 2.
set -euo pipefail

packages=(libusb-1.0-0 libegl1 libegl-mesa0 libgl1-mesa-dri libglvnd0)
# The shared object each package provides, for systems without dpkg.
libraries=(libusb-1.0.so.0 libEGL.so.1 libEGL_mesa.so.0 swrast_dri.so libGLdispatch.so.0)

if ! command -v dpkg-query >/dev/null 2>&1; then
  missing=()
  for library in "${libraries[@]}"; do
    if ! ldconfig -p 2>/dev/null | grep -q "$library" \
      && ! find /usr/lib /usr/lib64 -name "$library" -print -quit 2>/dev/null | grep -q .; then
      missing+=("$library")
    fi
  done
  if [ ${#missing[@]} -gt 0 ]; then
    echo "husky-sim: missing system libraries: ${missing[*]} (not a Debian/Ubuntu system:" \
      "install them with your package manager: libusb 1.0 and Mesa's EGL)" >&2
    exit 2
  fi
  exit 0
fi

missing=()
for package in "${packages[@]}"; do
  status=$(dpkg-query -W -f='${Status}' "$package" 2>/dev/null || true)
  [ "$status" = "install ok installed" ] || missing+=("$package")
done
[ ${#missing[@]} -eq 0 ] && exit 0

if [ "$(id -u)" -ne 0 ]; then
  echo "husky-sim: missing system libraries; install them with:" \
    "sudo apt-get install -y ${missing[*]}" >&2
  exit 2
fi
echo "installing system packages: ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq || true
apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
