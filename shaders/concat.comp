#version 430
// Channel concatenation, the GPU twin of kernels/concat.cpp: one invocation per output
// element (x = index within an image's output, y = image), copying from a or b.
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) readonly buffer A { float a[]; };
layout(std430, binding = 1) readonly buffer B { float b[]; };
layout(std430, binding = 2) writeonly buffer Output { float dst[]; };
uniform ivec4 u_dims;  // N, Ca, Cb, H * W

void main() {
  int i = int(gl_GlobalInvocationID.x), n = int(gl_GlobalInvocationID.y);
  int ca = u_dims.y * u_dims.w, cb = u_dims.z * u_dims.w;
  if (i >= ca + cb || n >= u_dims.x) return;
  dst[n * (ca + cb) + i] = i < ca ? a[n * ca + i] : b[n * cb + i - ca];
}
