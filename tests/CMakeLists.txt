# Every tests/<module>/<name>_test.cpp is one GoogleTest executable, registered as CTest test
# "<module>/<name>_test". Files named *_slow_test.cpp carry the label "slow": `./scanmerge.sh test` skips
# them, `./scanmerge.sh test --slow` and CI run them.
file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*_test.cpp)
foreach(source ${test_sources})
  file(RELATIVE_PATH rel ${CMAKE_CURRENT_SOURCE_DIR} ${source})
  get_filename_component(module ${rel} DIRECTORY)
  get_filename_component(name ${rel} NAME_WE)
  set(target ${module}_${name})
  add_executable(${target} ${source})
  target_compile_options(${target} PRIVATE ${SCANMERGE_WARNINGS})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_compile_definitions(${target} PRIVATE
    SCANMERGE_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets"
    SCANMERGE_BINARY_DIR="${PROJECT_BINARY_DIR}")
  # A test links its own module's library; tests of higher modules see the lower ones through it.
  # Tests of app/ run the executable itself.
  if(module STREQUAL "app")
    target_link_libraries(${target} PRIVATE scanmerge::geom)
    target_compile_definitions(${target} PRIVATE SCANMERGE_EXE="$<TARGET_FILE:scanmerge>")
    add_dependencies(${target} scanmerge)
  else()
    target_link_libraries(${target} PRIVATE scanmerge::${module})
    if(name MATCHES "_slow_test$")  # end-to-end checks of a module run the stages through the CLI
      target_compile_definitions(${target} PRIVATE SCANMERGE_EXE="$<TARGET_FILE:scanmerge>")
      add_dependencies(${target} scanmerge)
    endif()
  endif()
  target_link_libraries(${target} PRIVATE GTest::gtest GTest::gtest_main GTest::gmock)
  add_test(NAME ${module}/${name} COMMAND ${target})
  # Huge pages for malloc, as scanmerge.sh sets them: the image loops fault in far fewer pages.
  set_tests_properties(${module}/${name} PROPERTIES WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}
    ENVIRONMENT "GLIBC_TUNABLES=glibc.malloc.hugetlb=1")
  if(name MATCHES "_slow_test$")
    set_tests_properties(${module}/${name} PROPERTIES LABELS slow)
  endif()
endforeach()
