#version 430
// BEV rasterization, the GPU twin of kernels/raster.cpp (on what kernels/detail/raster_prepare.cpp prepares).
// One invocation per output pixel and channel (x = column, y = row, z = channel). It
// walks the channel's primitives, skips those whose pixel bounds miss it, counts the
// covered samples of each with the exact integer winding test, and max-combines
// value * covered / samples^2 into what the output already holds.
#ifndef LOCAL_X
#define LOCAL_X 16
#define LOCAL_Y 16
#define LOCAL_Z 1
#endif
// Samples per pixel axis: 1 (hard), 2 or 4 (anti-aliased).
#ifndef SAMPLES
#define SAMPLES 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

#include "common/fixed_point.glsl"
#include "common/raster_types.glsl"

layout(std430, binding = 0) readonly buffer Edges { ivec4 edges[]; };
layout(std430, binding = 1) readonly buffer Primitives { RasterPrimitive prims[]; };
layout(std430, binding = 2) readonly buffer ChannelBegin { int channel_begin[]; };
layout(std430, binding = 3) buffer Raster { float raster[]; };

uniform ivec2 u_size;     // (cols, rows)
uniform int u_channels;
uniform float u_inv_samples2;  // 1 / SAMPLES^2, exact (a power of two)

const int STEP = SUBPIXEL_ONE / SAMPLES;

void main() {
  int col = int(gl_GlobalInvocationID.x);
  int row = int(gl_GlobalInvocationID.y);
  int ch = int(gl_GlobalInvocationID.z);
  if (col >= u_size.x || row >= u_size.y || ch >= u_channels) return;

  uint index = (uint(ch) * uint(u_size.y) + uint(row)) * uint(u_size.x) + uint(col);
  float acc = raster[index];
  int su0 = col * SUBPIXEL_ONE + STEP / 2;
  int sv0 = row * SUBPIXEL_ONE + STEP / 2;

  int end = channel_begin[ch + 1];
  for (int p = channel_begin[ch]; p < end; ++p) {
    RasterPrimitive prim = prims[p];
    if (col < prim.col0 || col > prim.col1 || row < prim.row0 || row > prim.row1) continue;
    int winding[SAMPLES * SAMPLES];
    for (int s = 0; s < SAMPLES * SAMPLES; ++s) winding[s] = 0;
    for (int k = 0; k < prim.edge_count; ++k) {
      ivec4 e = edges[prim.first_edge + k];
      for (int i = 0; i < SAMPLES; ++i) {
        for (int j = 0; j < SAMPLES; ++j) {
          winding[i * SAMPLES + j] += edge_winding(e, su0 + j * STEP, sv0 + i * STEP);
        }
      }
    }
    int inside = 0;
    for (int s = 0; s < SAMPLES * SAMPLES; ++s) inside += winding[s] != 0 ? 1 : 0;
    if (inside > 0) {
      precise float coverage = float(inside) * u_inv_samples2;
      precise float v = prim.value * coverage;
      acc = max(acc, v);
    }
  }
  raster[index] = acc;
}
