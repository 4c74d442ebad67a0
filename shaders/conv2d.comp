#version 430
// 2D convolution with fused bias, residual add and ReLU or sigmoid: the GPU twin of
// kernels/conv2d.cpp (generic variant: any kernel size, stride, padding, dilation and
// groups). One invocation per output element: x = column, y = row, z = n * Cout + co.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) readonly buffer Weight { float wgt[]; };
layout(std430, binding = 2) readonly buffer Bias { float bias[]; };
layout(std430, binding = 3) readonly buffer Residual { float residual[]; };
layout(std430, binding = 4) writeonly buffer Output { float dst[]; };

uniform ivec4 u_in;       // N, Cin, H, W
uniform ivec4 u_out;      // N, Cout, Ho, Wo
uniform ivec2 u_kernel;   // KH, KW
uniform ivec2 u_stride;   // (h, w)
uniform ivec2 u_pad;
uniform ivec2 u_dilation;
uniform int u_groups;
uniform ivec4 u_flags;    // has bias, has residual, relu, sigmoid

void main() {
  int x = int(gl_GlobalInvocationID.x);
  int y = int(gl_GlobalInvocationID.y);
  int z = int(gl_GlobalInvocationID.z);
  if (x >= u_out.w || y >= u_out.z || z >= u_out.x * u_out.y) return;
  int n = z / u_out.y, co = z % u_out.y;
  int cg_in = u_in.y / u_groups, cg_out = u_out.y / u_groups;
  int g = co / cg_out;
  float acc = 0.0;
  for (int ci = 0; ci < cg_in; ++ci) {
    int plane = (n * u_in.y + g * cg_in + ci) * u_in.z * u_in.w;
    int wbase = (co * cg_in + ci) * u_kernel.x * u_kernel.y;
    for (int i = 0; i < u_kernel.x; ++i) {
      int yy = y * u_stride.x - u_pad.x + i * u_dilation.x;
      if (yy < 0 || yy >= u_in.z) continue;
      for (int j = 0; j < u_kernel.y; ++j) {
        int xx = x * u_stride.y - u_pad.y + j * u_dilation.y;
        if (xx < 0 || xx >= u_in.w) continue;
        acc += wgt[wbase + i * u_kernel.y + j] * src[plane + yy * u_in.w + xx];
      }
    }
  }
  int o = ((n * u_out.y + co) * u_out.z + y) * u_out.w + x;
  if (u_flags.x != 0) acc += bias[co];
  if (u_flags.y != 0) acc += residual[o];
  if (u_flags.z != 0) acc = max(acc, 0.0);
  if (u_flags.w != 0) acc = 1.0 / (1.0 + exp(-acc));
  dst[o] = acc;
}
