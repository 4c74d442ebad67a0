#version 430
// 2D convolution, register-tiled variant of conv2d.comp for groups = 1 and Cout a
// multiple of 4: each invocation computes 4 output channels x 4 output columns, so every
// input value loaded serves 4 channels and every weight 4 pixels (16 FMAs per 8 loads
// instead of 1 per 2). The kernel size, stride and dilation are compile-time constants:
// one program per shape class (1x1, 3x3, 3x3 stride 2, 7x7 stride 2, ...), loops
// unrolled. Same epilogue as conv2d.comp: bias, residual, ReLU or sigmoid.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
#ifndef KH
#define KH 3
#define KW 3
#define SH 1
#define SW 1
#define DH 1
#define DW 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) readonly buffer Weight { float wgt[]; };
layout(std430, binding = 2) readonly buffer Bias { float bias[]; };
layout(std430, binding = 3) readonly buffer Residual { float residual[]; };
layout(std430, binding = 4) writeonly buffer Output { float dst[]; };

uniform ivec4 u_in;     // N, Cin, H, W
uniform ivec4 u_out;    // N, Cout, Ho, Wo
uniform ivec2 u_pad;    // (h, w)
uniform ivec4 u_flags;  // has bias, has residual, relu, sigmoid

void main() {
  int x0 = int(gl_GlobalInvocationID.x) * 4;
  int y = int(gl_GlobalInvocationID.y);
  int z = int(gl_GlobalInvocationID.z);
  int blocks = u_out.y / 4;
  if (x0 >= u_out.w || y >= u_out.z || z >= u_out.x * blocks) return;
  int n = z / blocks, co0 = (z % blocks) * 4;
  vec4 acc[4] = vec4[4](vec4(0.0), vec4(0.0), vec4(0.0), vec4(0.0));  // [channel] (4 columns)
  int taps = u_in.y * KH * KW;
  for (int ci = 0; ci < u_in.y; ++ci) {
    int plane = (n * u_in.y + ci) * u_in.z * u_in.w;
    for (int i = 0; i < KH; ++i) {
      int yy = y * SH - u_pad.x + i * DH;
      if (yy < 0 || yy >= u_in.z) continue;
      int row = plane + yy * u_in.w;
      for (int j = 0; j < KW; ++j) {
        vec4 v;
        for (int t = 0; t < 4; ++t) {
          int xx = (x0 + t) * SW - u_pad.y + j * DW;
          v[t] = (xx >= 0 && xx < u_in.w) ? src[row + xx] : 0.0;
        }
        int w = (co0 * u_in.y + ci) * KH * KW + i * KW + j;
        acc[0] += wgt[w] * v;
        acc[1] += wgt[w + taps] * v;
        acc[2] += wgt[w + 2 * taps] * v;
        acc[3] += wgt[w + 3 * taps] * v;
      }
    }
  }
  for (int c = 0; c < 4; ++c) {
    int co = co0 + c;
    for (int t = 0; t < 4; ++t) {
      if (x0 + t >= u_out.w) break;
      int o = ((n * u_out.y + co) * u_out.z + y) * u_out.w + x0 + t;
      float a = acc[c][t];
      if (u_flags.x != 0) a += bias[co];
      if (u_flags.y != 0) a += residual[o];
      if (u_flags.z != 0) a = max(a, 0.0);
      if (u_flags.w != 0) a = 1.0 / (1.0 + exp(-a));
      dst[o] = a;
    }
  }
}
