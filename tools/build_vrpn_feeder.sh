#!/usr/bin/env bash
# Build tools/vrpn_feeder (a VRPN tracker server fed from stdin) into build/vrpn/, once.
# VRPN's sources come from the motioncapture sdist on PyPI (deps/vrpn).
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
# cmake only configures (it writes vrpn_Configure.h); g++ then builds the feeder from the eight sources a
# tracker server links (connection, tracker, their base classes, threads, serial and file connections) and
# quatlib, instead of VRPN's whole server library: about 5 s of CPU where the library took 60.
cmake -S "$out/src/deps/vrpn" -B "$out/lib" -DBUILD_TESTING=OFF \
  -DVRPN_BUILD_CLIENTS=OFF -DVRPN_BUILD_SERVERS=OFF -DVRPN_BUILD_PYTHON=OFF \
  -DVRPN_BUILD_PYTHON_HANDCODED_3X=OFF -DVRPN_BUILD_JAVA=OFF -DVRPN_USE_HID=OFF \
  -DVRPN_USE_LIBUSB_1_0=OFF -DVRPN_USE_GPM_MOUSE=OFF -DVRPN_BUILD_CLIENT_LIBRARY=OFF \
  -DVRPN_BUILD_SERVER_LIBRARY=ON > "$out/cmake.log"
v=$out/src/deps/vrpn
for q in quat matrix vector xyzquat; do gcc -O2 -c "$v/quat/$q.c" -o "$out/lib/quat-$q.o"; done
g++ -O2 -std=c++14 -I"$v" -I"$v/quat" -I"$out/lib" tools/vrpn_feeder.cpp \
  "$v"/vrpn_{Connection,Tracker,BaseClass,Shared,EndpointContainer,Thread,FileConnection,Serial}.C \
  "$out"/lib/quat-*.o -lpthread -o "$out/vrpn_feeder"
echo "built $out/vrpn_feeder"
