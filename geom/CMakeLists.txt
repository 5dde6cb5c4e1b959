# CGAL (the visibility mesher's Delaunay triangulation) and Boost.Graph (its max-flow) are private:
# CGAL's -frounding-math stays in this library, and no public header names either.
scanmerge_library(geom
  PUBLIC_DEPS Eigen3::Eigen Threads::Threads nlohmann_json::nlohmann_json
  PRIVATE_DEPS nanoflann::nanoflann spdlog::spdlog CGAL::CGAL Boost::graph)
