file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(scanmerge ${sources})
target_compile_options(scanmerge PRIVATE ${SCANMERGE_WARNINGS})
target_compile_definitions(scanmerge PRIVATE SCANMERGE_VERSION="${PROJECT_VERSION}"
  SCANMERGE_ASSETS_DIR="${PROJECT_SOURCE_DIR}/assets")
target_link_libraries(scanmerge PRIVATE scanmerge::geom scanmerge::render scanmerge::optimize
  scanmerge::sim scanmerge::pipeline CLI11::CLI11 spdlog::spdlog fmt::fmt
  nlohmann_json::nlohmann_json)
