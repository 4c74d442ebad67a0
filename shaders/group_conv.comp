#version 430
// Per-timestep group convolution (cross-correlation, zero padding, same size), the GPU
// twin of kernels/group_conv.cpp. A workgroup computes a LOCAL_X x LOCAL_Y output tile
// of one timestep (z = t): it stages the tile's input with its K - 1 halo and the
// timestep's kernel in shared memory, then each invocation does K * K multiply-adds.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
#ifndef KSIZE
#define KSIZE 19
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Input { float src[]; };
layout(std430, binding = 1) readonly buffer Kernels { float kern[]; };
layout(std430, binding = 2) writeonly buffer Output { float dst[]; };

uniform ivec2 u_size;  // (W, H)
uniform int u_steps;

const int R = KSIZE / 2;
const int TILE_W = LOCAL_X + KSIZE - 1;
const int TILE_H = LOCAL_Y + KSIZE - 1;
shared float tile[TILE_H * TILE_W];
shared float wk[KSIZE * KSIZE];

void main() {
  int t = int(gl_WorkGroupID.z);
  ivec2 origin = ivec2(gl_WorkGroupID.xy) * ivec2(LOCAL_X, LOCAL_Y);
  int lid = int(gl_LocalInvocationIndex);
  const int threads = LOCAL_X * LOCAL_Y;
  int plane = u_size.x * u_size.y;
  // Stage the input tile (zero outside the image) and the kernel: every invocation takes
  // part, so the barrier below is reached in uniform control flow.
  for (int i = lid; i < TILE_H * TILE_W; i += threads) {
    int x = origin.x + i % TILE_W - R;
    int y = origin.y + i / TILE_W - R;
    bool inside = t < u_steps && x >= 0 && y >= 0 && x < u_size.x && y < u_size.y;
    tile[i] = inside ? src[t * plane + y * u_size.x + x] : 0.0;
  }
  for (int i = lid; i < KSIZE * KSIZE; i += threads) wk[i] = t < u_steps ? kern[t * KSIZE * KSIZE + i] : 0.0;
  barrier();
  ivec2 local = ivec2(gl_LocalInvocationID.xy);
  ivec2 p = origin + local;
  if (t >= u_steps || p.x >= u_size.x || p.y >= u_size.y) return;
  float acc = 0.0;
  for (int i = 0; i < KSIZE; ++i) {
    int row = (local.y + i) * TILE_W + local.x;
    for (int j = 0; j < KSIZE; ++j) acc += wk[i * KSIZE + j] * tile[row + j];
  }
  dst[t * plane + p.y * u_size.x + p.x] = acc;
}
