#version 430
// Fully connected layer, the GPU twin of kernels/linear.cpp: one invocation per output
// feature (x) and batch row (y), bias and ReLU fused.
#ifndef LOCAL_X
#define LOCAL_X 64
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) readonly buffer Weight { float wgt[]; };
layout(std430, binding = 2) readonly buffer Bias { float bias[]; };
layout(std430, binding = 3) writeonly buffer Output { float dst[]; };
uniform ivec3 u_dims;   // N, I (features), O (outputs)
uniform ivec2 u_flags;  // has bias, relu

void main() {
  int o = int(gl_GlobalInvocationID.x), n = int(gl_GlobalInvocationID.y);
  if (o >= u_dims.z || n >= u_dims.x) return;
  float acc = 0.0;
  for (int i = 0; i < u_dims.y; ++i) acc += wgt[o * u_dims.y + i] * src[n * u_dims.y + i];
  if (u_flags.x != 0) acc += bias[o];
  if (u_flags.y != 0) acc = max(acc, 0.0);
  dst[n * u_dims.z + o] = acc;
}
