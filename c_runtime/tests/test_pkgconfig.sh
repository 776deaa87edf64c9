#!/bin/sh
# Compile and run a small program against the build tree with pkg-config alone:
#   cc my.c $(pkg-config --cflags --libs quadnmpc)   (shared library)
#   cc my.c $(pkg-config --static --cflags --libs quadnmpc) with the .a   (static, as firmware)
set -eu
BUILD=$(cd "${1:-build}" && pwd)
HERE=$(cd "$(dirname "$0")" && pwd)
OUT=$(mktemp -d)
trap 'rm -rf "$OUT"' EXIT
export PKG_CONFIG_PATH="$BUILD/lib/pkgconfig"
pkg-config --exists quadnmpc
cc -std=c99 -Wall -Wextra -Werror "$HERE/../examples/consumer/consumer.c" $(pkg-config --cflags --libs quadnmpc) -o "$OUT/shared"
EXPECT="quadnmpc $(pkg-config --modversion quadnmpc) ok"
[ "$("$OUT/shared")" = "$EXPECT" ]
ldd "$OUT/shared" | grep -q "libquadnmpc.so.0 => $BUILD/lib/"
cc -std=c99 -Wall -Wextra -Werror "$HERE/../examples/consumer/consumer.c" $(pkg-config --cflags quadnmpc) \
  "$BUILD/lib/libquadnmpc.a" $(pkg-config --static --libs-only-other --libs-only-L ipopt) \
  $(pkg-config --static --libs quadnmpc | sed "s/-lquadnmpc//") -o "$OUT/static"
[ "$("$OUT/static")" = "$EXPECT" ]
! ldd "$OUT/static" | grep -q libquadnmpc
echo "ok pkgconfig (shared and static)"
