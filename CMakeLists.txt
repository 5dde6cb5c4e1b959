cmake_minimum_required(VERSION 3.25)
project(scanmerge VERSION 0.1.0 LANGUAGES CXX)

option(SCANMERGE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SCANMERGE_BUILD_BENCHMARKS "Build the Google Benchmark targets" OFF)
option(SCANMERGE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(SCANMERGE_BUILD_FUZZERS "Build libFuzzer targets (clang)" OFF)
if(SCANMERGE_BUILD_FUZZERS)
  if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "SCANMERGE_BUILD_FUZZERS needs clang (CXX=clang++-14); scripts/fuzz.sh sets it up")
  endif()
  # Every library the fuzzers link is instrumented for coverage and checked by ASan+UBSan; fuzz/ adds
  # the libFuzzer runtime to its own targets only.
  add_compile_options(-fsanitize=address,undefined,fuzzer-no-link -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(SCANMERGE_SANITIZE)
  # GCC 12's -Wmaybe-uninitialized misfires on instrumented code (libstdc++'s <regex>); the plain
  # builds keep it.
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined
                      -Wno-maybe-uninitialized)
  add_link_options(-fsanitize=address,undefined)
endif()

include(cmake/Dependencies.cmake)
include(cmake/ScanmergeTargets.cmake)

# One folder, one library, one namespace; arrows point down DESIGN.md's table only.
add_subdirectory(geom)
add_subdirectory(render)
add_subdirectory(optimize)
add_subdirectory(sim)
add_subdirectory(pipeline)
add_subdirectory(app)

if(SCANMERGE_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(SCANMERGE_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
if(SCANMERGE_BUILD_FUZZERS)
  add_subdirectory(fuzz)
endif()
