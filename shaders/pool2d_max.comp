#version 430
// max_pool2d, the GPU twin of kernels/pool2d.cpp: one invocation per output element
// (x, y, z = plane); padding never wins.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) writeonly buffer Output { float dst[]; };
uniform ivec3 u_in;    // planes, H, W
uniform ivec2 u_out;   // Ho, Wo
uniform ivec3 u_pool;  // kernel, stride, pad

void main() {
  int x = int(gl_GlobalInvocationID.x), y = int(gl_GlobalInvocationID.y), z = int(gl_GlobalInvocationID.z);
  if (x >= u_out.y || y >= u_out.x || z >= u_in.x) return;
  int y0 = max(0, y * u_pool.y - u_pool.z), y1 = min(u_in.y, y * u_pool.y - u_pool.z + u_pool.x);
  int x0 = max(0, x * u_pool.y - u_pool.z), x1 = min(u_in.z, x * u_pool.y - u_pool.z + u_pool.x);
  float m = uintBitsToFloat(0xff800000u);  // -inf
  int base = z * u_in.y * u_in.z;
  for (int yy = y0; yy < y1; ++yy)
    for (int xx = x0; xx < x1; ++xx) m = max(m, src[base + yy * u_in.z + xx]);
  dst[(z * u_out.x + y) * u_out.y + x] = m;
}
