#!/bin/bash
# The arm64 sysroot of `make cross ARCH=aarch64`, built from downloaded Debian 12 packages:
#   c_runtime/cross/aarch64_sysroot.sh build/aarch64
# Debian's Ipopt packages are not multi-arch co-installable (installing coinor-libipopt-dev:arm64
# removes the amd64 one), so nothing here is installed: apt resolves the closure against a private,
# empty package status with arm64 as its only architecture (the host's dpkg is left alone), and
# each .deb is unpacked with dpkg-deb -x. The .debs are kept under <dir>/debs: a re-run is offline
# (it downloads again only when the package lists below change).
set -euo pipefail
OUT=$(mkdir -p "$1" && cd "$1" && pwd)
SYSROOT="$OUT/sysroot"
APT="$OUT/apt"
DEBS="$OUT/debs"
# What the runtime needs at run time, with their dependency closure: Ipopt (MUMPS, BLAS/LAPACK,
# gfortran), SuiteSparse LDL + AMD, libstdc++.
RUNTIME=(coinor-libipopt1v5 libldl2 libamd2 libsuitesparseconfig5 libstdc++6)
# Headers, ipopt.pc and the .so links that ipopt.pc's Libs name; without their dependencies (those
# would bring compilers, MPI and perl for arm64).
DEV=(coinor-libipopt-dev libsuitesparse-dev libmumps-seq-dev libblas-dev liblapack-dev libgfortran-12-dev)

WANTED="${RUNTIME[*]} / ${DEV[*]}"
# Debug::NoLocking: the private state needs no lock, and the host's dpkg lock (other apt runs) is
# not ours to wait for; Sandbox::User: _apt may not write into the work tree.
opts=(-o "Dir::State=$APT/state" -o "Dir::State::status=$APT/state/status"
      -o "Dir::Cache=$APT/cache" -o "Dir::Cache::archives=$DEBS"
      -o APT::Architecture=arm64 -o APT::Architectures::=arm64
      -o APT::Install-Recommends=false -o Debug::NoLocking=true -o APT::Sandbox::User=root -qq)
if [ "$(cat "$DEBS/.wanted" 2>/dev/null)" != "$WANTED" ]; then
    rm -rf "$DEBS" "$APT"
    mkdir -p "$APT/state/lists/partial" "$APT/cache" "$DEBS/partial"
    : > "$APT/state/status"
    echo "aarch64 sysroot: resolving and downloading arm64 packages into $DEBS"
    apt-get "${opts[@]}" update
    apt-get "${opts[@]}" -y --download-only install "${RUNTIME[@]}"
    (cd "$DEBS" && apt-get "${opts[@]}" download "${DEV[@]}")
    echo "$WANTED" > "$DEBS/.wanted"
fi
rm -rf "$SYSROOT.partial" && mkdir -p "$SYSROOT.partial"
for deb in "$DEBS"/*.deb; do dpkg-deb -x "$deb" "$SYSROOT.partial"; done
# update-alternatives links that dpkg-deb -x does not make: Debian's reference BLAS and LAPACK live in
# blas/ and lapack/ and are linked into the multiarch dir at install time.
MA="$SYSROOT.partial/usr/lib/aarch64-linux-gnu"
for alt in blas lapack; do
    for f in "$MA/$alt"/lib*.so*; do
        [ -e "$f" ] && ln -sfn "$alt/$(basename "$f")" "$MA/$(basename "$f")"
    done
done
rm -rf "$SYSROOT" && mv "$SYSROOT.partial" "$SYSROOT"
touch "$SYSROOT/.complete"
echo "aarch64 sysroot: $SYSROOT ($(ls "$DEBS"/*.deb | wc -l) packages)"
