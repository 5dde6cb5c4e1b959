#!/usr/bin/env bash
# Entry point for a fresh Debian 12 machine: set up, build, then run the demo or the tests.
#   ./scanmerge.sh demo [WORKSPACE] [OPTION...]   set up, build, run the main job on the built-in
#                                     synthetic scene (options as `scanmerge demo --help`, e.g. --tc 0.25)
#   ./scanmerge.sh test [--slow]      set up, build, run the test suite through CTest (--slow adds the slower set)
#   ./scanmerge.sh test --sanitize    the default suite built with ASan + UBSan at -O1 (in build-san/)
#   ./scanmerge.sh build              set up and build only (build/ in Release)
# Environment: BUILD_DIR (default build), BUILD_TYPE (default Release), CMAKE_ARGS (extra -D options).
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
build_dir="${BUILD_DIR:-$root/build}"
build_type="${BUILD_TYPE:-Release}"
jobs="$(nproc)"
build_targets=""  # empty: all
# Transparent huge pages for malloc: fewer page faults in the image loops (3x faster SIFT here).
export GLIBC_TUNABLES="${GLIBC_TUNABLES:-glibc.malloc.hugetlb=1}"

build() {
  "$root/scripts/setup.sh" "$@"
  # shellcheck disable=SC2086
  cmake -S "$root" -B "$build_dir" -G Ninja -DCMAKE_BUILD_TYPE="$build_type" ${CMAKE_ARGS:-}
  # shellcheck disable=SC2086
  cmake --build "$build_dir" -j "$jobs" ${build_targets:+--target $build_targets}
}

cmd="${1:-}"
shift || true
case "$cmd" in
  build)
    build
    ;;
  test)
    labels=(-LE slow)
    if [[ "${1:-}" == "--slow" ]]; then
      labels=()
      build "$root/scripts/packages-slow.txt"
    elif [[ "${1:-}" == "--sanitize" ]]; then
      # -O1 without debug info, asserts on (no NDEBUG), benchmarks and fuzzers off: the build is
      # most of the cost (about 30 CPU minutes here); ASan's reports still name the functions.
      build_dir="${BUILD_DIR:-$root/build-san}"
      build_type=Release
      CMAKE_ARGS="${CMAKE_ARGS:-} -DSCANMERGE_SANITIZE=ON -DCMAKE_CXX_FLAGS_RELEASE=-O1"
      CMAKE_ARGS+=" -DSCANMERGE_BUILD_BENCHMARKS=OFF -DSCANMERGE_BUILD_FUZZERS=OFF"
      # Only what the default suite runs: the CLI and every test but the slow ones (the target of
      # tests/<module>/<name>_test.cpp is <module>_<name>_test, tests/CMakeLists.txt).
      build_targets=scanmerge
      for source in "$root"/tests/*/*_test.cpp; do
        [[ "$source" == *_slow_test.cpp ]] && continue
        build_targets+=" $(basename "$(dirname "$source")")_$(basename "$source" .cpp)"
      done
      # Leaks that belong to system libraries are listed, each with its reason, in the file.
      export LSAN_OPTIONS="suppressions=$root/scripts/lsan.supp:print_suppressions=0"
      export ASAN_OPTIONS="detect_leaks=1:abort_on_error=1:strict_string_checks=1"
      export UBSAN_OPTIONS="print_stacktrace=1:halt_on_error=1"
      build
    else
      build
    fi
    ctest --test-dir "$build_dir" --output-on-failure -j "$jobs" "${labels[@]}"
    ;;
  demo)
    # The workspace comes first or as --workspace; by default ws/demo. Anything else goes to
    # `scanmerge demo` as it is, so that an option is never taken for a folder's name.
    workspace="$root/ws/demo"
    if [[ $# -gt 0 && "$1" != -* ]]; then
      workspace="$1"
      shift
    fi
    demo_args=()
    while [[ $# -gt 0 ]]; do
      if [[ "$1" == --workspace && $# -gt 1 ]]; then
        workspace="$2"
        shift 2
      elif [[ "$1" == --workspace=* ]]; then
        workspace="${1#--workspace=}"
        shift
      else
        demo_args+=("$1")
        shift
      fi
    done
    build
    "$build_dir/app/scanmerge" demo --workspace "$workspace" "${demo_args[@]}"
    ;;
  *)
    sed -n '2,8p' "${BASH_SOURCE[0]}" | sed 's/^# \{0,1\}//'
    exit 2
    ;;
esac
