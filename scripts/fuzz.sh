#!/usr/bin/env bash
# Builds the libFuzzer targets of fuzz/ in build-fuzz (clang-14, ASan + UBSan) and runs each for a set
# time, one after the other.
#
#   scripts/fuzz.sh [SECONDS] [FORMAT...]     SECONDS per target (default 60); FORMATs of fuzz_<FORMAT>
#                                             (default: all of ply ptx obj colmap_text colmap_binary
#                                             manifest)
#
# Each target works in build-fuzz/fuzz-work/<format>/: corpus/ starts as a copy of fuzz/corpus/<format>/
# (which is never written) and keeps what the fuzzer adds across runs; crashes/ collects the inputs
# that crashed, threw something other than scanmerge::Error, broke a reader's promise (fuzz/readers.h),
# ran over 2 s or over the memory limits; fuzz.log is libFuzzer's output. Per target the script prints
# executions, executions per second and the crashes of this run, grouped by where they happened, each
# group with its smallest input. Exit code 1 when some target crashed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
build="$root/build-fuzz"
work="$build/fuzz-work"
all_formats=(ply ptx obj colmap_text colmap_binary manifest)

seconds="${1:-60}"
[[ "$seconds" =~ ^[1-9][0-9]*$ ]] || { echo "fuzz: SECONDS must be a positive integer" >&2; exit 2; }
shift $(($# > 0 ? 1 : 0))
formats=("$@")
((${#formats[@]} > 0)) || formats=("${all_formats[@]}")
for format in "${formats[@]}"; do
  [[ " ${all_formats[*]} " == *" $format "* ]] || { echo "fuzz: unknown format '$format'" >&2; exit 2; }
done

# The largest input per format: room for a header and a few records, no more, so that mutations stay
# on structure.
max_len_of() {
  case "$1" in
    ply | ptx | colmap_text) echo 8192 ;;
    *) echo 4096 ;;
  esac
}

# --- Toolchain (idempotent, like scripts/setup.sh) and the project's own packages.
"$root/scripts/setup.sh"
missing=()
for pkg in clang-14 libfuzzer-14-dev libclang-rt-14-dev; do
  status="$(dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null || true)"
  [[ "$status" == "install ok installed" ]] || missing+=("$pkg")
done
if ((${#missing[@]} > 0)); then
  echo "fuzz: installing ${missing[*]}"
  sudo=""
  [[ "$(id -u)" == 0 ]] || sudo="sudo"
  export DEBIAN_FRONTEND=noninteractive
  $sudo apt-get update -q
  $sudo apt-get install -y -q --no-install-recommends "${missing[@]}"
fi

# --- Configure and build (one job: the machine is shared).
CC=clang-14 CXX=clang++-14 cmake -S "$root" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
  -DSCANMERGE_BUILD_FUZZERS=ON -DSCANMERGE_BUILD_TESTS=OFF >/dev/null
targets=()
for format in "${formats[@]}"; do targets+=("fuzz_$format"); done
cmake --build "$build" --target "${targets[@]}" -j1

# Scratch folders (fuzz/target.h) of fuzz processes that are gone, such as those that crashed.
clear_scratch() {
  local dir pid
  for dir in /dev/shm/scanmerge-fuzz-* "${TMPDIR:-/tmp}"/scanmerge-fuzz-*; do
    [[ -d "$dir" ]] || continue
    pid="${dir##*-}"
    [[ "$pid" =~ ^[0-9]+$ && ! -d "/proc/$pid" ]] && rm -rf "$dir"
  done
  return 0
}

# What a crash input does, as two lines: a key to group by (the sanitizer's or libFuzzer's verdict, or
# the type of the uncaught exception, and the first frame in the project's sources outside fuzz/, that
# is the reader that failed), then the message.
describe_crash() {
  local bin="$1" file="$2" out kind frame detail
  out="$("$bin" -runs=1 -timeout=2 -rss_limit_mb=2048 -malloc_limit_mb=1024 "$file" 2>&1 || true)"
  out="$(sed -E 's#/(dev/shm|tmp)/scanmerge-fuzz-[0-9]+#<scratch>#g' <<<"$out")"
  kind="$(grep -m1 -oE 'ERROR: (AddressSanitizer|LeakSanitizer|libFuzzer): [a-z-]+|runtime error: .*|terminate called after throwing an instance of .*' <<<"$out" || true)"
  detail="$(grep -m1 -E 'what\(\):|runtime error:|^(READ|WRITE) of size|out-of-memory|-timeout|leak of' <<<"$out" |
    sed -E 's/^ +//' | cut -c1-300 || true)"
  kind="${kind/terminate called after throwing an instance of/uncaught}"
  kind="$(sed -E 's/^runtime error: ([^:]*).*/UBSan: \1/' <<<"${kind:-no report on rerun (flaky?)}")"
  frame="$(grep -E '^ +#[0-9]+ 0x[0-9a-f]+ in ' <<<"$out" | grep -F "$root/" | grep -vF "$root/fuzz/" |
    head -1 | sed -E 's/^ +#[0-9]+ 0x[0-9a-f]+ in //; s#'"$root"'/##' || true)"
  echo "${kind} at ${frame:-no project frame}"
  echo "${detail}"
}

# UBSan stops at its first report (the build has -fno-sanitize-recover) and shows where.
export UBSAN_OPTIONS="print_stacktrace=1${UBSAN_OPTIONS:+:$UBSAN_OPTIONS}"
summary=()
crashed=0
for format in "${formats[@]}"; do
  bin="$build/fuzz/fuzz_$format"
  dir="$work/$format"
  mkdir -p "$dir/corpus" "$dir/crashes"
  cp -n "$root/fuzz/corpus/$format/"* "$dir/corpus/" 2>/dev/null || true
  before="$(mktemp)"
  ls "$dir/crashes" >"$before"
  echo "fuzz: $format for ${seconds}s (max_len $(max_len_of "$format")) in $dir"
  start=$SECONDS
  # Fork mode with the ignore flags goes on past a crash, so one run can find several bugs.
  "$bin" -fork=1 -ignore_crashes=1 -ignore_timeouts=1 -ignore_ooms=1 \
    -max_total_time="$seconds" -max_len="$(max_len_of "$format")" -timeout=2 \
    -rss_limit_mb=2048 -malloc_limit_mb=1024 -dict="$root/fuzz/dict/$format.dict" \
    -artifact_prefix="$dir/crashes/" "$dir/corpus" >"$dir/fuzz.log" 2>&1 || true
  elapsed=$((SECONDS - start))
  last="$(grep -E '^#[0-9]+: cov:' "$dir/fuzz.log" | tail -1 || true)"
  execs="$(sed -E 's/^#([0-9]+):.*/\1/' <<<"${last:-#0:}")"
  failures="$(sed -nE 's/.*oom\/timeout\/crash: ([0-9]+\/[0-9]+\/[0-9]+).*/\1/p' <<<"$last")"
  rate=$((execs / (elapsed > 0 ? elapsed : 1)))
  mapfile -t new < <(ls "$dir/crashes" | grep -vxF -f "$before" || true)
  rm -f "$before"
  echo "fuzz: $format: $execs executions, $rate/s, oom/timeout/crash ${failures:-0/0/0}," \
    "${#new[@]} new crash files"
  if ((${#new[@]} > 0)); then
    crashed=1
    # Group by verdict and place; show the smallest input of each group and its message.
    declare -A smallest=() count=() size=() detail=()
    for name in "${new[@]}"; do
      file="$dir/crashes/$name"
      { read -r what; read -r message; } < <(describe_crash "$bin" "$file")
      bytes="$(stat -c %s "$file")"
      count[$what]=$((${count[$what]:-0} + 1))
      if [[ -z "${size[$what]:-}" || "$bytes" -lt "${size[$what]}" ]]; then
        size[$what]=$bytes
        smallest[$what]="$file"
        detail[$what]="$message"
      fi
    done
    for what in "${!count[@]}"; do
      echo "  ${count[$what]}x $what"
      echo "     ${detail[$what]}"
      echo "     smallest: ${smallest[$what]} (${size[$what]} bytes)"
    done
    unset smallest count size detail
  fi
  clear_scratch
  summary+=("$(printf '%-14s %10s executions %7s/s   crash files: %s' "$format" "$execs" "$rate" "${#new[@]}")")
done

echo "fuzz: summary (${seconds}s per target)"
printf '  %s\n' "${summary[@]}"
exit "$crashed"
