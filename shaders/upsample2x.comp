#version 430
// x2 upsampling, the GPU twin of kernels/upsample2x.cpp (MODE 0 nearest, 1 bilinear
// with align_corners = False), same expression order as the CPU.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
#ifndef MODE
#define MODE 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;
layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) writeonly buffer Output { float dst[]; };
uniform ivec3 u_in;  // planes, H, W

void taps(int d, int size, out int i0, out int i1, out float f) {
  float s = max(0.0, (float(d) + 0.5) * 0.5 - 0.5);
  i0 = int(s);
  i1 = min(i0 + 1, size - 1);
  f = s - float(i0);
}

void main() {
  int x = int(gl_GlobalInvocationID.x), y = int(gl_GlobalInvocationID.y), z = int(gl_GlobalInvocationID.z);
  int h = u_in.y, w = u_in.z;
  if (x >= 2 * w || y >= 2 * h || z >= u_in.x) return;
  int base = z * h * w;
  float v;
#if MODE == 0
  v = src[base + (y / 2) * w + x / 2];
#else
  int y0, y1, x0, x1;
  float fy, fx;
  taps(y, h, y0, y1, fy);
  taps(x, w, x0, x1, fx);
  float a = src[base + y0 * w + x0], b = src[base + y0 * w + x1];
  float c = src[base + y1 * w + x0], d = src[base + y1 * w + x1];
  float top = a + fx * (b - a);
  float bottom = c + fx * (d - c);
  v = top + fy * (bottom - top);
#endif
  dst[(z * 2 * h + y) * 2 * w + x] = v;
}
