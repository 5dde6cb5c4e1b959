cmake_minimum_required(VERSION 3.25)
project(scanmerge VERSION 0.1.0 LANGUAGES CXX)

option(SCANMERGE_BUILD_TESTS "Build the GoogleTest suite" ON)
option(SCANMERGE_BUILD_BENCHMARKS "Build the Google Benchmark targets" OFF)
option(SCANMERGE_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

if(SCANMERGE_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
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
