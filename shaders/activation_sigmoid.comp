#version 430
// sigmoid, the GPU twin of kernels/activation.cpp: 1 / (1 + exp(-x)).
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) buffer Data { float data[]; };
uniform int u_count;

void main() {
  int i = int(gl_GlobalInvocationID.x);
  if (i >= u_count) return;
  data[i] = 1.0 / (1.0 + exp(-data[i]));
}
