# Warnings for our own code only; dependencies come in as SYSTEM includes.
set(SCANMERGE_WARNINGS -Wall -Wextra -Wpedantic -Wshadow -Wnon-virtual-dtor -Wno-unknown-pragmas)

# scanmerge_library(NAME folder DEPS ...): the library of one folder, all its *.cpp (tests excluded),
# as target scanmerge_<folder> with alias scanmerge::<folder>.
function(scanmerge_library folder)
  cmake_parse_arguments(ARG "" "" "PUBLIC_DEPS;PRIVATE_DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
  add_library(scanmerge_${folder} ${sources})
  add_library(scanmerge::${folder} ALIAS scanmerge_${folder})
  target_include_directories(scanmerge_${folder} PUBLIC ${PROJECT_SOURCE_DIR})
  target_compile_options(scanmerge_${folder} PRIVATE ${SCANMERGE_WARNINGS})
  target_link_libraries(scanmerge_${folder} PUBLIC ${ARG_PUBLIC_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
endfunction()
