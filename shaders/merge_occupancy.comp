#version 430
// O_nd[t] = max(O_agent[t], O_static, 1 - O_drivable): kernels/merge_occupancy.h.
// One invocation per pixel (x) and timestep (y = t); exact, like the CPU kernel.
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Agent { float agent[]; };
layout(std430, binding = 1) readonly buffer Static { float static_occ[]; };
layout(std430, binding = 2) readonly buffer Drivable { float drivable[]; };
layout(std430, binding = 3) writeonly buffer NonDrivable { float non_drivable[]; };

uniform int u_plane;  // H * W
uniform int u_steps;  // T

void main() {
  int i = int(gl_GlobalInvocationID.x);
  int t = int(gl_GlobalInvocationID.y);
  if (i >= u_plane || t >= u_steps) return;
  int idx = t * u_plane + i;
  non_drivable[idx] = max(max(agent[idx], static_occ[i]), 1.0 - drivable[i]);
}
