scanmerge_library(geom
  PUBLIC_DEPS Eigen3::Eigen Threads::Threads
  PRIVATE_DEPS nanoflann::nanoflann spdlog::spdlog)
