# The stages. SIFT matching and Canny filtering (OpenCV) live here, as DESIGN.md says.
scanmerge_library(pipeline
  PUBLIC_DEPS scanmerge::geom scanmerge::render scanmerge::optimize nlohmann_json::nlohmann_json
  PRIVATE_DEPS opencv_core opencv_imgproc opencv_features2d opencv_calib3d spdlog::spdlog fmt::fmt
    OpenImageIO::OpenImageIO Threads::Threads)
