#version 430
// The agent term of eq. 1 on the collision grid: kernels/place_occupancy.h.
//   agent[t, r, c] = max(cut(occupancy[t, r - row_offset, c - col_offset]), tracked[t, r, c])
// One invocation per destination pixel (x) and timestep (y); exact, like the CPU kernel
// (a copy, a compare and a max).
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Occupancy { float occupancy[]; };
layout(std430, binding = 1) readonly buffer Tracked { float tracked[]; };
layout(std430, binding = 2) writeonly buffer Agent { float agent[]; };

uniform ivec2 u_src;     // occupancy (cols, rows)
uniform ivec2 u_dst;     // agent (cols, rows)
uniform ivec2 u_offset;  // source (row, col) lands at (row + x, col + y)
uniform int u_steps;     // T
uniform float u_cut;     // > 0: v >= cut ? 1 : 0
uniform int u_tracked;   // 1: max with tracked

void main() {
  int i = int(gl_GlobalInvocationID.x);
  int t = int(gl_GlobalInvocationID.y);
  int plane = u_dst.x * u_dst.y;
  if (i >= plane || t >= u_steps) return;
  int r = i / u_dst.x - u_offset.x;
  int c = i % u_dst.x - u_offset.y;
  float v = 0.0;
  if (r >= 0 && r < u_src.y && c >= 0 && c < u_src.x) v = occupancy[(t * u_src.y + r) * u_src.x + c];
  if (u_cut > 0.0) v = v >= u_cut ? 1.0 : 0.0;
  if (u_tracked != 0) v = max(v, tracked[t * plane + i]);
  agent[t * plane + i] = v;
}
