scanmerge_library(pipeline
  PUBLIC_DEPS scanmerge::geom nlohmann_json::nlohmann_json)
