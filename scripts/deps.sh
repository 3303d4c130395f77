#!/bin/sh
# shellcheck disable=SC2086 # package lists are words: split on purpose
# Ensures the Debian packages that building and testing libbond need. Quiet and fast when they
# are all there. When some are missing: as root, installs them with apt-get; otherwise prints
# the apt-get line to run and fails.
#
#   scripts/deps.sh [EXTRA-PACKAGE...]   check (and install) the list, plus the extras
#   scripts/deps.sh --fuzz               the same with what make fuzz needs
#   scripts/deps.sh --list               print the list and the fuzz packages (CI installs
#                                        exactly these: it runs make fuzz too)
set -eu

# gcc and libc6-dev: with --no-install-recommends gcc alone brings no C library headers.
# libsuitesparse-dev: klu.h and libklu.so (libsundials-dev does not pull them in).
# liblapacke-dev: lapacke.h, and liblapacke.so.3 that linearisation loads for its eigenvalues.
# libplplot-dev and plplot-driver-cairo: `bond plot` (SVG through PLplot's svg driver, PNG
# and PDF through its cairo driver, a separate package).
# libzip-dev: bond export-fmu writes the FMU (a zip archive) with libzip.
PACKAGES="gcc libc6-dev make pkg-config libxml2-dev libsundials-dev libsuitesparse-dev libgraphviz-dev liblapacke-dev libplplot-dev plplot-driver-cairo libzip-dev libopenmpi-dev openmpi-bin"
# make fuzz: clang, and libFuzzer's runtime (libclang_rt.fuzzer), which clang only recommends.
FUZZ_PACKAGES="clang libclang-rt-dev"

if [ "${1:-}" = "--list" ]; then
    echo $PACKAGES $FUZZ_PACKAGES
    exit 0
fi
if [ "${1:-}" = "--fuzz" ]; then
    shift
    set -- $FUZZ_PACKAGES "$@"
fi
wanted="$PACKAGES $*"

if ! command -v dpkg-query >/dev/null 2>&1; then
    echo "deps: not a Debian system; make sure these (or their equivalents) are installed: $wanted" >&2
    exit 0
fi

# One dpkg-query call for the whole list; unknown packages print nothing on stdout.
# shellcheck disable=SC2016 # ${...} is dpkg-query's format, not the shell's
installed=" $(dpkg-query -W -f='${db:Status-Abbrev} ${Package}\n' $wanted 2>/dev/null |
              sed -n 's/^ii  *//p' | tr '\n' ' ') "
missing=""
for package in $wanted; do
    case "$installed" in
    *" $package "*) ;;
    *) missing="$missing $package" ;;
    esac
done
[ -z "$missing" ] && exit 0
missing=${missing# }

if [ "$(id -u)" -eq 0 ]; then
    echo "deps: installing $missing" >&2
    export DEBIAN_FRONTEND=noninteractive
    apt-get update && apt-get install -y --no-install-recommends $missing
else
    echo "libbond needs Debian packages that are not installed; run:" >&2
    echo "sudo apt-get install -y $missing"
    exit 1
fi
