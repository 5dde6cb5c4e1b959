#version 450 core
// Stencil mask for a chunk drawn after points of higher index: passes (and so marks) the pixels
// whose winner so far has an index at or above the chunk's end.

layout(binding = 0) uniform isampler2D winner_index;
layout(location = 0) uniform int chunk_end;

void main() {
  if (texelFetch(winner_index, ivec2(gl_FragCoord.xy), 0).r < chunk_end) discard;
}
