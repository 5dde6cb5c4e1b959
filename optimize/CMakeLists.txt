scanmerge_library(optimize
  PUBLIC_DEPS scanmerge::geom)
