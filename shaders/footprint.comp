#version 430
// Ego footprint kernels, the GPU twin of kernels/footprint.cpp: one workgroup per
// timestep t. Each invocation counts covered samples for its pixels of the K x K grid
// with the raster's exact winding test (the box of step t is channel t of the prepared
// raster), the workgroup sums the counts exactly (integers), then every pixel is
// normalised so the kernel sums to 1.
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
#ifndef SAMPLES
#define SAMPLES 4
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

#include "common/fixed_point.glsl"
#include "common/raster_types.glsl"

layout(std430, binding = 0) readonly buffer Edges { ivec4 edges[]; };
layout(std430, binding = 1) readonly buffer Primitives { RasterPrimitive prims[]; };
layout(std430, binding = 2) readonly buffer ChannelBegin { int channel_begin[]; };
layout(std430, binding = 3) writeonly buffer Kernels { float kernels[]; };

uniform int u_size;   // K
uniform int u_steps;  // T

const int STEP = SUBPIXEL_ONE / SAMPLES;
const int MAX_PIXELS_PER_INVOCATION = 8;  // K*K <= 8 * LOCAL_X is checked by the host

shared uint total;

int covered_samples(int t, int row, int col) {
  int inside = 0;
  for (int p = channel_begin[t]; p < channel_begin[t + 1]; ++p) {
    RasterPrimitive prim = prims[p];
    if (col < prim.col0 || col > prim.col1 || row < prim.row0 || row > prim.row1) continue;
    for (int i = 0; i < SAMPLES; ++i) {
      for (int j = 0; j < SAMPLES; ++j) {
        int su = col * SUBPIXEL_ONE + STEP / 2 + j * STEP;
        int sv = row * SUBPIXEL_ONE + STEP / 2 + i * STEP;
        int w = 0;
        for (int k = 0; k < prim.edge_count; ++k) w += edge_winding(edges[prim.first_edge + k], su, sv);
        inside += w != 0 ? 1 : 0;
      }
    }
  }
  return inside;
}

void main() {
  int t = int(gl_WorkGroupID.x);  // uniform per workgroup: barriers stay in uniform flow
  int lid = int(gl_LocalInvocationID.x);
  if (lid == 0) total = 0u;
  barrier();
  int pixels = u_size * u_size;
  int counts[MAX_PIXELS_PER_INVOCATION];
  for (int n = 0; n < MAX_PIXELS_PER_INVOCATION; ++n) {
    int i = lid + n * LOCAL_X;
    counts[n] = (t < u_steps && i < pixels) ? covered_samples(t, i / u_size, i % u_size) : 0;
    atomicAdd(total, uint(counts[n]));
  }
  barrier();
  if (t >= u_steps) return;
  float inv_s2 = 1.0 / float(SAMPLES * SAMPLES);  // exact: a power of two
  float sum = float(total) * inv_s2;              // exact: an integer over a power of two
  float inv = total > 0u ? 1.0 / sum : 0.0;
  for (int n = 0; n < MAX_PIXELS_PER_INVOCATION; ++n) {
    int i = lid + n * LOCAL_X;
    if (i < pixels) kernels[t * pixels + i] = (float(counts[n]) * inv_s2) * inv;
  }
}
