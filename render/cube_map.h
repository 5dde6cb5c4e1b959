// The virtual cube of the ground-view synthesis (Sec. III-B of the paper): six 90-degree pinhole
// cameras at one centre in the scan's own frame, in OpenGL's face order +X, -X, +Y, -Y, +Z, -Z.
//
// The face axes follow the OpenGL cube-map table (OpenGL 4.6 core specification, Sec. 8.13 "Cube
// Map Texture Selection", the table "Selection of cube map images based on major axis direction of
// texture coordinates"): a direction r lands on the face of its major axis at
// s = (sc / |ma| + 1) / 2, t = (tc / |ma| + 1) / 2, with
//   face  sc    tc    ma        image right  image down  viewing direction
//   +X    -rz   -ry   rx        -Z           +Y          +X
//   -X    +rz   -ry   rx        +Z           +Y          -X
//   +Y    +rx   +rz   ry        +X           -Z          +Y
//   -Y    +rx   -rz   ry        +X           +Z          -Y
//   +Z    +rx   -ry   rz        +X           +Y          +Z
//   -Z    -rx   -ry   rz        -X           +Y          -Z
// Image right is the s axis. GL's t runs up its images (texel row 0 is the bottom one), and ours
// run down (row 0 on top), so image down is the -t axis. Read with t down instead, every face would
// be mirrored, its "rotation" of determinant -1, and the synthetic images would not match photos
// (SIFT is not mirror-invariant). A face image uploaded to a GL cube map therefore goes bottom row
// first. With Z up, as scans are, the +Y face is upright, -Y upside down and +-X on their sides.
#pragma once

#include <array>
#include <string_view>
#include <vector>

#include <Eigen/Core>

#include "geom/camera.h"
#include "render/splat.h"

namespace scanmerge::render {

enum class CubeFace : int {
  kPositiveX = 0,
  kNegativeX = 1,
  kPositiveY = 2,
  kNegativeY = 3,
  kPositiveZ = 4,
  kNegativeZ = 5,
};

inline constexpr int kNumCubeFaces = 6;
inline constexpr std::array<CubeFace, kNumCubeFaces> kCubeFaces = {
    CubeFace::kPositiveX, CubeFace::kNegativeX, CubeFace::kPositiveY,
    CubeFace::kNegativeY, CubeFace::kPositiveZ, CubeFace::kNegativeZ};

// "px", "nx", "py", "ny", "pz", "nz": for file names.
std::string_view CubeFaceName(CubeFace face);

// The face camera's rotation cam_from_scan, entries 0 and +-1: its rows are the scan-frame
// directions of image right (camera x), image down (camera y) and the viewing direction (camera z)
// of the table above.
Eigen::Matrix3d CubeFaceRotation(CubeFace face);

// A size x size PINHOLE camera with fx = fy = cx = cy = size / 2: a 90-degree field of view whose
// image borders are the cube's edges. Throws std::invalid_argument for size < 1.
geom::Camera CubeFaceCamera(int size);

// The six views of a cube map centred at centre_in_scan (the scan origin in the paper), in the
// order of kCubeFaces: cam_from_scan = (R, -R centre).
std::vector<SplatView> CubeMapViews(
    int size, const Eigen::Vector3d& centre_in_scan = Eigen::Vector3d::Zero());

}  // namespace scanmerge::render
