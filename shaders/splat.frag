#version 450 core
// A landed point: its colour, index and scaled depth; the depth test (GL_LESS, or GL_LEQUAL on a
// backward pass) keeps the winner. Every landed fragment is counted, 64 bits wide: the high word
// goes up when the low one wraps.

flat in vec4 splat_color;
flat in int splat_index;
flat in float splat_depth;

layout(location = 16) uniform bool count_landed;
layout(binding = 0, offset = 0) uniform atomic_uint landed_low;
layout(binding = 0, offset = 4) uniform atomic_uint landed_high;

layout(location = 0) out vec4 color;
layout(location = 1) out int index;

void main() {
  if (count_landed && atomicCounterIncrement(landed_low) == 0xFFFFFFFFu) {
    atomicCounterIncrement(landed_high);
  }
  gl_FragDepth = splat_depth;
  color = splat_color;
  index = splat_index;
}
