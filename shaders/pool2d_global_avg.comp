#version 430
// global_avg_pool, the GPU twin of kernels/pool2d.cpp: one workgroup per plane, a
// shared-memory tree reduction of the workgroup's partial sums.
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) writeonly buffer Output { float dst[]; };
uniform int u_plane;  // H * W
shared float partial[LOCAL_X];

void main() {
  int p = int(gl_WorkGroupID.x), lid = int(gl_LocalInvocationID.x);
  float s = 0.0;
  for (int i = lid; i < u_plane; i += LOCAL_X) s += src[p * u_plane + i];
  partial[lid] = s;
  barrier();
  for (int step = LOCAL_X / 2; step > 0; step /= 2) {
    if (lid < step) partial[lid] += partial[lid + step];
    barrier();
  }
  if (lid == 0) dst[p] = partial[0] / float(u_plane);
}
