#version 430
// Point selection, the GPU twin of kernels/select_points.cpp. One workgroup per
// timestep. Keys are 64-bit (hi, lo) integers, identical to the CPU's: MODE 0
// ("nearest") hi = squared distance to the anchor in 1/4-pixel units, MODE 1 ("top")
// hi = value in descending order; lo = pixel index, so keys are unique. A radix select
// over the 8 bytes of the key finds the key of the count-th smallest; the keys at or
// below it are gathered, sorted (at most MAX_COUNT) and written in key order.
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
#ifndef MODE
#define MODE 0
#endif
#ifndef MAX_COUNT
#define MAX_COUNT 256
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) readonly buffer Map { float map[]; };
layout(std430, binding = 1) readonly buffer Anchors { ivec2 anchors[]; };
layout(std430, binding = 2) writeonly buffer OutIndex { int out_index[]; };
layout(std430, binding = 3) writeonly buffer OutValue { float out_value[]; };
layout(std430, binding = 4) writeonly buffer OutCount { int out_count[]; };

uniform ivec2 u_size;  // (W, H)
uniform int u_count;   // points per step, <= MAX_COUNT
uniform float u_threshold;

shared uint hist[256];
shared uvec2 prefix;
shared uvec2 mask;
shared uint remaining;
shared uint candidates;
shared uint selected;
shared uvec2 chosen[MAX_COUNT];

bool key_of(int base, int i, ivec2 anchor, out uvec2 key) {
  float v = map[base + i];
#if MODE == 0
  if (!(v >= u_threshold)) return false;
  int du = (i % u_size.x) * 4 + 2 - anchor.x;
  int dv = (i / u_size.x) * 4 + 2 - anchor.y;
  key = uvec2(uint(du * du + dv * dv), uint(i));
#else
  uint bits = floatBitsToUint(v);
  uint ordered = (bits & 0x80000000u) != 0u ? ~bits : (bits | 0x80000000u);
  key = uvec2(~ordered, uint(i));
#endif
  return true;
}

bool key_less(uvec2 a, uvec2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); }

void main() {
  int t = int(gl_WorkGroupID.x);
  int lid = int(gl_LocalInvocationID.x);
  int plane = u_size.x * u_size.y;
  int base = t * plane;
#if MODE == 0
  ivec2 anchor = anchors[t];
#else
  ivec2 anchor = ivec2(0);  // "top" has no anchor: the buffer is bound but never read
#endif
  if (lid == 0) {
    prefix = uvec2(0u);
    mask = uvec2(0u);
    candidates = 0u;
    selected = 0u;
  }
  barrier();
  uvec2 k;
  for (int i = lid; i < plane; i += LOCAL_X) {
    if (key_of(base, i, anchor, k)) atomicAdd(candidates, 1u);
  }
  barrier();
  uint want = min(uint(u_count), candidates);  // the same in every invocation
  if (lid == 0) remaining = want;
  for (int pass = 0; pass < 8; ++pass) {
    for (int b = lid; b < 256; b += LOCAL_X) hist[b] = 0u;
    barrier();
    int shift = 24 - 8 * (pass % 4);
    bool on_hi = pass < 4;
    if (want > 0u) {
      for (int i = lid; i < plane; i += LOCAL_X) {
        if (key_of(base, i, anchor, k) && (k.x & mask.x) == prefix.x && (k.y & mask.y) == prefix.y) {
          atomicAdd(hist[((on_hi ? k.x : k.y) >> uint(shift)) & 255u], 1u);
        }
      }
    }
    barrier();
    if (lid == 0 && want > 0u) {
      uint below = 0u;
      uint b = 0u;
      for (; b < 255u; ++b) {
        if (below + hist[b] >= remaining) break;
        below += hist[b];
      }
      remaining -= below;
      if (on_hi) {
        prefix.x |= b << uint(shift);
        mask.x |= 255u << uint(shift);
      } else {
        prefix.y |= b << uint(shift);
        mask.y |= 255u << uint(shift);
      }
    }
    barrier();
  }
  // prefix is now the key of the want-th smallest: gather every key at or below it.
  if (want > 0u) {
    for (int i = lid; i < plane; i += LOCAL_X) {
      if (key_of(base, i, anchor, k) && !key_less(prefix, k)) {
        uint slot = atomicAdd(selected, 1u);
        if (slot < uint(MAX_COUNT)) chosen[slot] = k;
      }
    }
  }
  barrier();
  if (lid == 0) {
    int n = int(min(selected, want));
    for (int i = 1; i < n; ++i) {  // insertion sort: n <= MAX_COUNT, usually ~40
      uvec2 x = chosen[i];
      int j = i;
      for (; j > 0 && key_less(x, chosen[j - 1]); --j) chosen[j] = chosen[j - 1];
      chosen[j] = x;
    }
    for (int i = 0; i < n; ++i) {
      int index = int(chosen[i].y);
      out_index[t * u_count + i] = index;
      out_value[t * u_count + i] = map[base + index];
    }
    out_count[t] = n;
  }
}
