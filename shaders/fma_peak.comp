#version 430
// FP32 peak microbenchmark (bench/bench_gpu_peak.cpp): 8 independent vec4 FMA chains per
// invocation, u_iterations deep; 64 flops per iteration. The sum is written so that no
// chain can be removed. Not a pipeline kernel: the yardstick for "% of peak".
#ifndef LOCAL_X
#define LOCAL_X 256
#define LOCAL_Y 1
#define LOCAL_Z 1
#endif
layout(local_size_x = LOCAL_X, local_size_y = LOCAL_Y, local_size_z = LOCAL_Z) in;

layout(std430, binding = 0) writeonly buffer Output { float dst[]; };

uniform int u_iterations;
uniform float u_seed;

void main() {
  uint id = gl_GlobalInvocationID.x;
  vec4 a0 = vec4(u_seed + float(id)), a1 = a0 + 1.0, a2 = a0 + 2.0, a3 = a0 + 3.0;
  vec4 a4 = a0 + 4.0, a5 = a0 + 5.0, a6 = a0 + 6.0, a7 = a0 + 7.0;
  const vec4 m = vec4(0.999999), c = vec4(1e-7);
  for (int i = 0; i < u_iterations; ++i) {
    a0 = fma(a0, m, c); a1 = fma(a1, m, c); a2 = fma(a2, m, c); a3 = fma(a3, m, c);
    a4 = fma(a4, m, c); a5 = fma(a5, m, c); a6 = fma(a6, m, c); a7 = fma(a7, m, c);
  }
  vec4 s = a0 + a1 + a2 + a3 + a4 + a5 + a6 + a7;
  dst[id] = s.x + s.y + s.z + s.w;
}
