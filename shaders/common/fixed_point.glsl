// Exact fixed-point geometry shared by the raster shaders (kernels/raster.h is the spec).

// Fractional bits of the fixed-point pixel grid (kernels::kSubpixelBits).
const int SUBPIXEL_ONE = 256;

// a*b < c*d, exactly, for 32-bit a..d whose products need up to 63 bits: imulExtended
// gives the 64-bit product as (msb, lsb); compare msb signed, then lsb unsigned.
bool mul_less(int a, int b, int c, int d) {
  int ab_hi, ab_lo, cd_hi, cd_lo;
  imulExtended(a, b, ab_hi, ab_lo);
  imulExtended(c, d, cd_hi, cd_lo);
  return ab_hi < cd_hi || (ab_hi == cd_hi && uint(ab_lo) < uint(cd_lo));
}

// Winding contribution of directed edge e = (u0, v0, u1, v1) at sample (su, sv): +1 or
// -1 when the sample lies in the edge's half-open v range [lo.v, hi.v) and strictly
// left of the edge's crossing, else 0. This is kernels::sample_winding, term by term.
int edge_winding(ivec4 e, int su, int sv) {
  bool up = e.y < e.w;
  ivec2 lo = up ? e.xy : e.zw;
  ivec2 hi = up ? e.zw : e.xy;
  if (sv < lo.y || sv >= hi.y) return 0;
  return mul_less(su - lo.x, hi.y - lo.y, hi.x - lo.x, sv - lo.y) ? (up ? 1 : -1) : 0;
}
