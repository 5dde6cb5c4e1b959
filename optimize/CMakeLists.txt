# Ceres stays private: no public header of optimize/ includes it.
scanmerge_library(optimize
  PUBLIC_DEPS scanmerge::geom
  PRIVATE_DEPS Ceres::ceres fmt::fmt)
