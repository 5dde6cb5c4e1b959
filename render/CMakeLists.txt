# Embree is private: no public header of render/ includes it (DESIGN.md).
scanmerge_library(render
  PUBLIC_DEPS scanmerge::geom
  PRIVATE_DEPS embree Threads::Threads OpenImageIO::OpenImageIO)
