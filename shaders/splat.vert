#version 450 core
// One laser point into one framebuffer tile of a view, by the rasterization rule of
// render/splat.h: the same float operations in the same order, none fused (precise), x / z
// correctly rounded through double. A point that does not land, or lands outside the tile, goes
// outside the clip volume and is dropped there.

layout(location = 0) in vec3 point_in_scan;
layout(location = 1) in vec4 point_color;  // unsigned bytes, normalized

layout(location = 0) uniform float rotation[9];  // cam_from_scan, row-major
layout(location = 9) uniform vec3 translation;
layout(location = 10) uniform vec4 intrinsics;  // fx, fy, cx, cy
layout(location = 11) uniform ivec2 view_size;  // width, height
layout(location = 12) uniform ivec4 tile;       // first column, first row, width, height
layout(location = 13) uniform float near_z;
layout(location = 14) uniform float depth_scale;  // 2^-k
layout(location = 15) uniform int first_index;    // index of vertex 0

flat out vec4 splat_color;
flat out int splat_index;
flat out float splat_depth;

// Bit tests, not comparisons: a compiler may assume that no float is NaN or infinite.
bool IsFinite(float f) { return (floatBitsToUint(f) & 0x7F800000u) != 0x7F800000u; }

void main() {
  gl_Position = vec4(2.0, 2.0, 2.0, 1.0);
  splat_color = point_color;
  splat_index = first_index + gl_VertexID;
  splat_depth = 1.0;
  vec3 p = point_in_scan;
  if (!(IsFinite(p.x) && IsFinite(p.y) && IsFinite(p.z))) return;
  precise float x = ((rotation[0] * p.x + rotation[1] * p.y) + rotation[2] * p.z) + translation.x;
  precise float y = ((rotation[3] * p.x + rotation[4] * p.y) + rotation[5] * p.z) + translation.y;
  precise float z = ((rotation[6] * p.x + rotation[7] * p.y) + rotation[8] * p.z) + translation.z;
  if (!(IsFinite(z) && z > near_z)) return;
  precise float u = intrinsics.x * float(double(x) / double(z)) + intrinsics.z;
  precise float v = intrinsics.y * float(double(y) / double(z)) + intrinsics.w;
  if (!(IsFinite(u) && IsFinite(v) && u >= 0.0 && u <= float(view_size.x) && v >= 0.0 &&
        v <= float(view_size.y))) {
    return;
  }
  ivec2 pixel = min(ivec2(int(u), int(v)), view_size - 1) - tile.xy;
  if (any(lessThan(pixel, ivec2(0))) || any(greaterThanEqual(pixel, tile.zw))) return;
  // The centre of the pixel; GL's row r is image row r.
  gl_Position = vec4(vec2(2 * pixel + 1) / vec2(tile.zw) - 1.0, 0.0, 1.0);
  precise float depth = z * depth_scale;
  splat_depth = depth;
}
