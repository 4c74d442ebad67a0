// std430 mirror of kernels::RasterPrimitive (32 bytes, all 4-byte scalars).
struct RasterPrimitive {
  int channel;
  int first_edge;
  int edge_count;
  float value;
  int col0;
  int row0;
  int col1;
  int row1;
};
