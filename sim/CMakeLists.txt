# The synthetic world. Besides geom and render it uses OpenCV for the SfM simulator's real SIFT work
# (DESIGN.md lists geom and render only; simulating SfM from rendered images needs a feature detector)
# and optimize for the bundle adjustment every SfM ends with.
scanmerge_library(sim
  PUBLIC_DEPS scanmerge::geom scanmerge::render nlohmann_json::nlohmann_json
  PRIVATE_DEPS scanmerge::optimize opencv_core opencv_features2d spdlog::spdlog fmt::fmt)
