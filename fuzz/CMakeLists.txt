# libFuzzer targets, one per file format: fuzz/fuzz_<format>.cpp becomes fuzz_<format>. Built only
# with -DSCANMERGE_BUILD_FUZZERS=ON under clang; the root CMakeLists.txt then compiles every library
# with ASan, UBSan and coverage instrumentation. scripts/fuzz.sh configures, builds and runs them.
file(GLOB fuzz_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fuzz_*.cpp)
foreach(source ${fuzz_sources})
  get_filename_component(target ${source} NAME_WE)
  add_executable(${target} ${source})
  target_compile_options(${target} PRIVATE ${SCANMERGE_WARNINGS} -fsanitize=fuzzer)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
  target_link_libraries(${target} PRIVATE scanmerge::geom)
  if(target STREQUAL "fuzz_manifest")
    target_link_libraries(${target} PRIVATE scanmerge::pipeline)
  endif()
endforeach()
