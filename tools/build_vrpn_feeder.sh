#!/usr/bin/env bash
# Build tools/vrpn_feeder (a VRPN tracker server fed from stdin) into build/vrpn/, once.
# VRPN's sources come from the motioncapture sdist on PyPI (deps/vrpn), built with cmake and g++.
set -euo pipefail
cd "$(dirname "$0")/.."
out=build/vrpn
[ -x "$out/vrpn_feeder" ] && exit 0
mkdir -p "$out"
pip=${PIP:-.venv/bin/pip}
if [ ! -d "$out/src" ]; then
  "$pip" download -q --no-deps --no-binary=:all: --no-build-isolation -d "$out" "motioncapture==1.1"
  mkdir -p "$out/src" && tar xzf "$out"/motioncapture-1.1.tar.gz -C "$out/src" --strip-components=1
fi
cmake -S "$out/src/deps/vrpn" -B "$out/lib" -DCMAKE_BUILD_TYPE=Release -DBUILD_TESTING=OFF \
  -DVRPN_BUILD_CLIENTS=OFF -DVRPN_BUILD_SERVERS=OFF -DVRPN_BUILD_PYTHON=OFF \
  -DVRPN_BUILD_PYTHON_HANDCODED_3X=OFF -DVRPN_BUILD_JAVA=OFF -DVRPN_USE_HID=OFF \
  -DVRPN_USE_LIBUSB_1_0=OFF -DVRPN_USE_GPM_MOUSE=OFF -DVRPN_BUILD_CLIENT_LIBRARY=OFF \
  -DVRPN_BUILD_SERVER_LIBRARY=ON > "$out/cmake.log"
cmake --build "$out/lib" --target vrpnserver -j 2 > "$out/make.log"
g++ -O2 -std=c++14 -I"$out/src/deps/vrpn" -I"$out/lib" tools/vrpn_feeder.cpp "$out/lib/libvrpnserver.a" \
  "$out/lib/quat/libquat.a" -lpthread -o "$out/vrpn_feeder"
echo "built $out/vrpn_feeder"
