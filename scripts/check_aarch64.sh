#!/usr/bin/env bash
# Builds the feature module and its GoogleTest tests for aarch64 (Jetson, Raspberry Pi 4/5)
# with Debian's cross compiler and runs them under qemu, on an x86-64 Debian 12 machine:
#   sudo scripts/check_aarch64.sh [WORK_DIR]
# Nothing arm64 is installed: OpenCV's arm64 libraries are downloaded and unpacked into
# WORK_DIR/sysroot (the arm64 architecture is added to dpkg only for the download). Two stubs
# stand in for what that sysroot lacks: libGLX (OpenCV's core links it for OpenGL interop the
# tests never use) and cv::imread (no arm64 imgcodecs; the two sample frames the tests read are
# converted to PGM first). Only the features tests run: the rest of the core needs arm64 Ceres
# and OctoMap, which this does not fetch (everything compiles; see the loop at the end).
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
WORK="${1:-/tmp/semnav-aarch64}"
SYSROOT="$WORK/sysroot"
LIB="$SYSROOT/usr/lib/aarch64-linux-gnu"
mkdir -p "$WORK/debs" "$SYSROOT" "$WORK/frames"

command -v aarch64-linux-gnu-g++ >/dev/null && command -v qemu-aarch64-static >/dev/null ||
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends g++-aarch64-linux-gnu qemu-user-static

if [ ! -e "$LIB/libopencv_core.so.406" ]; then
  dpkg --add-architecture arm64
  apt-get update -qq
  (cd "$WORK/debs" && apt-get download libopencv-core406:arm64 libopencv-imgproc406:arm64 \
     libopencv-features2d406:arm64 libopencv-flann406:arm64 libtbb12:arm64 libtbbmalloc2:arm64 \
     libgomp1:arm64 liblapack3:arm64 libblas3:arm64 libgfortran5:arm64 zlib1g:arm64) || true
  dpkg --remove-architecture arm64
  apt-get update -qq
  for deb in "$WORK"/debs/*.deb; do dpkg -x "$deb" "$SYSROOT"; done
  ln -sf blas/libblas.so.3 "$LIB/libblas.so.3"
  ln -sf lapack/liblapack.so.3 "$LIB/liblapack.so.3"
  cp -r /usr/aarch64-linux-gnu/lib/. "$SYSROOT/lib/aarch64-linux-gnu/"
  ln -sf aarch64-linux-gnu/ld-linux-aarch64.so.1 "$SYSROOT/lib/ld-linux-aarch64.so.1"
fi

cat > "$WORK/glx_stub.cpp" <<'EOF'
extern "C" {
void* glXGetProcAddressARB(const unsigned char*) { return nullptr; }
void* glXGetCurrentDisplay() { return nullptr; }
void* glXGetCurrentContext() { return nullptr; }
}
EOF
aarch64-linux-gnu-g++ -shared -fPIC "$WORK/glx_stub.cpp" -o "$LIB/libGLX.so.0"

cat > "$WORK/imread_stub.cpp" <<EOF
#include <fstream>
#include <opencv2/core.hpp>
namespace cv {
Mat imread(const String& filename, int) {
    const std::string base = filename.substr(filename.rfind('/') + 1);
    std::ifstream in("$WORK/frames/" + base.substr(0, base.rfind('.')) + ".pgm", std::ios::binary);
    std::string magic;
    int w = 0, h = 0, maxval = 0;
    in >> magic >> w >> h >> maxval;
    in.get();
    if (!in || magic != "P5") return Mat();
    Mat m(h, w, CV_8U);
    in.read(reinterpret_cast<char*>(m.data), w * h);
    return m;
}
}  // namespace cv
EOF
"$ROOT/.venv/bin/python" - "$ROOT" "$WORK/frames" <<'EOF'
import sys
from PIL import Image
root, out = sys.argv[1], sys.argv[2]
for name in ("1000.000000", "1002.000000"):
    Image.open(f"{root}/data/sample/rgb/{name}.jpg").convert("L").save(f"{out}/{name}.pgm")
EOF

# OpenCV's headers are the same for both architectures; only cvconfig lives in the x86 tree.
INCLUDES=(-I"$ROOT/cpp/include" -I/usr/include/opencv4 -I/usr/include/x86_64-linux-gnu/opencv4
          -I/usr/include/eigen3)
aarch64-linux-gnu-g++ -std=c++17 -O2 -ffp-contract=off -DSEMNAV_SAMPLE_DIR="\"$ROOT/data/sample\"" \
  "$ROOT"/cpp/src/features/{orb_extractor,fast_grid,image_pyramid,orb_descriptor,keypoint_distribution,orb_config}.cpp \
  "$ROOT"/cpp/src/core/*.cpp "$ROOT/cpp/tests/features/test_orb_extractor.cpp" "$WORK/imread_stub.cpp" \
  /usr/src/googletest/googletest/src/gtest-all.cc /usr/src/googletest/googletest/src/gtest_main.cc \
  "${INCLUDES[@]}" -I/usr/src/googletest/googletest -I/usr/src/googletest/googletest/include \
  -L"$LIB" -l:libopencv_features2d.so.406 -l:libopencv_imgproc.so.406 -l:libopencv_core.so.406 \
  -Wl,-rpath-link,"$LIB":"$SYSROOT/lib/aarch64-linux-gnu" -lpthread -o "$WORK/test_features_aarch64"
QEMU_LD_PREFIX="$SYSROOT" LD_LIBRARY_PATH="$LIB:$SYSROOT/lib/aarch64-linux-gnu" \
  qemu-aarch64-static "$WORK/test_features_aarch64"

echo "-- every C++ core source compiles for aarch64:"
mkdir -p "$WORK/include-x86" && cp /usr/include/x86_64-linux-gnu/jconfig.h "$WORK/include-x86/"
for source in "$ROOT"/cpp/src/*/*.cpp; do
  aarch64-linux-gnu-g++ -std=c++17 -O1 -Wall -Wextra -Wno-unused-parameter -fsyntax-only "$source" \
    "${INCLUDES[@]}" -I"$WORK/include-x86"
done
echo "aarch64: feature tests passed, $(ls "$ROOT"/cpp/src/*/*.cpp | wc -l) sources compiled"
