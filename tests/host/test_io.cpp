// Tensor files and pictures: .npy round trips and clear errors, PNG output.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "host/features/demo_scene.h"
#include "host/ops/raster_op.h"
#include "host/report/raster_image.h"
#include "host/scene/vehicle.h"
#include "host/tensor/npy.h"

namespace hoplan {
namespace {

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("hoplan_test_" + std::to_string(::getpid()) + "_" + name)).string();
}

// load_npy's error message for the file, or "no error".
std::string npy_error(const std::string& path) {
  try {
    load_npy(path);
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "no error";
}

TEST(Npy, RoundTrip) {
  Tensor t({1, 2, 3, 4});
  for (std::size_t i = 0; i < t.size(); ++i) t.data()[i] = static_cast<float>(i) - 3.5f;
  const std::string p = temp_path("rt.npy");
  save_npy(p, t);
  const Tensor back = load_npy(p);
  EXPECT_EQ(back.shape(), t.shape());
  EXPECT_EQ(back.storage(), t.storage());
  EXPECT_FALSE(std::filesystem::exists(p + ".tmp"));
  std::filesystem::remove(p);
}

TEST(Npy, BadFilesNameTheProblem) {
  const std::string p = temp_path("bad.npy");
  auto message = [&] { return npy_error(p); };
  { std::ofstream(p) << "not numpy"; }
  EXPECT_NE(message().find("bad magic"), std::string::npos);
  Tensor t({1, 1, 2, 2});
  save_npy(p, t);
  std::filesystem::resize_file(p, std::filesystem::file_size(p) - 4);
  EXPECT_NE(message().find("data truncated"), std::string::npos) << message();
  EXPECT_NE(message().find(p), std::string::npos);
  std::filesystem::remove(p);
  EXPECT_NE(message().find("cannot open"), std::string::npos);
}

// A .npy with this header (version 1) and `data_bytes` zero bytes of data.
void write_npy_raw(const std::string& path, const std::string& dict, std::size_t data_bytes) {
  std::string header = dict;
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::ofstream f(path, std::ios::binary);
  f.write("\x93NUMPY\x01\x00", 8);
  f.put(static_cast<char>(header.size() & 0xff));
  f.put(static_cast<char>(header.size() >> 8));
  f << header << std::string(data_bytes, '\0');
}

// The header is parsed as the dict it is, and sizes are checked against the file before
// anything is allocated.
TEST(Npy, HeadersAreParsedNotSearched) {
  const std::string p = temp_path("hdr.npy");
  auto message = [&] { return npy_error(p); };
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': False, 'shape': (2, 3), }", 24);
  EXPECT_EQ(message(), "no error");
  EXPECT_EQ(load_npy(p).shape(), (Shape{1, 1, 2, 3}));
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': False, 'shape': (-2, 3), }", 24);
  EXPECT_NE(message().find("'shape' must hold non-negative integers"), std::string::npos) << message();
  write_npy_raw(p, "{'descr': '<f8', 'note': \"'descr': '<f4'\", 'fortran_order': False, 'shape': (2,), }", 16);
  EXPECT_NE(message().find("unknown field 'note'"), std::string::npos) << message();
  write_npy_raw(p, "{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }", 16);
  EXPECT_NE(message().find("'descr' must be '<f4'"), std::string::npos) << message();
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': True, 'shape': (2,), }", 8);
  EXPECT_NE(message().find("'fortran_order' must be False"), std::string::npos) << message();
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': False, 'shape': (99999999999,), }", 8);
  EXPECT_NE(message().find("exceeds 2^31 - 1"), std::string::npos) << message();
  // A small file claiming 4 GB: refused before a byte is allocated.
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': False, 'shape': (1000000000,), }", 4);
  EXPECT_NE(message().find("needs more bytes than the file holds"), std::string::npos) << message();
  EXPECT_NE(message().find(p), std::string::npos);
  write_npy_raw(p, "{'descr': '<f4', 'fortran_order': False, 'shape': (65536, 65536, 65536, 65536), }", 4);
  EXPECT_NE(message().find("needs more bytes than the file holds"), std::string::npos) << message();
  std::filesystem::remove(p);
}

TEST(Png, DemoPictureIsWrittenAndReadable) {
  Tensor raster;
  ops::RasterOp op{ops::ComputeDevice()};
  op.run(features::make_demo_scene(), kernels::kRasterGrid, features::kRasterChannels, kernels::Coverage::AntiAlias2,
         raster);
  const report::RgbImage img = report::raster_picture(raster);
  const std::string p = temp_path("demo.png");
  report::write_png(p, img);
  const report::RgbImage back = report::read_png(p);
  EXPECT_EQ(back.width, img.width);
  EXPECT_EQ(back.height, img.height);
  EXPECT_EQ(back.pixels, img.pixels);
  std::filesystem::remove(p);
  EXPECT_THROW(report::write_png("/nonexistent-dir/x.png", img), std::runtime_error);
}

TEST(DemoScene, EgoFootprintMatchesThePacifica) {
  // Channel 0 holds the ego box about the rear axle: with 4 x 4 samples its covered
  // area is the Pacifica's 5.176 m x 2.297 m = 47.6 px, to within the sample grid.
  Tensor raster;
  ops::RasterOp op{ops::ComputeDevice()};
  op.run(features::make_demo_scene(), kernels::kRasterGrid, features::kRasterChannels, kernels::Coverage::AntiAlias4,
         raster);
  double ego = 0;
  for (int y = 0; y < 224; ++y)
    for (int x = 0; x < 224; ++x) ego += raster.at(0, features::kChannelEgo, y, x);
  const auto& v = scene::kPacifica;
  const double area_px = v.length() * v.width / (0.5 * 0.5);
  EXPECT_NEAR(ego, area_px, (2 * (v.length() + v.width) / 0.5) / 4 / 2);
  // The rear axle pixel row: the box runs 4.049 m ahead (8.1 px up) and 1.127 m behind.
  EXPECT_GT(raster.at(0, 0, 112 - 8, 112), 0.0f);
  EXPECT_EQ(raster.at(0, 0, 112 - 10, 112), 0.0f);
  EXPECT_GT(raster.at(0, 0, 112 + 1, 112), 0.0f);
  EXPECT_EQ(raster.at(0, 0, 112 + 4, 112), 0.0f);
  // The speed plane is constant: 8 m/s / 30.
  EXPECT_FLOAT_EQ(raster.at(0, features::kChannelSpeed, 0, 0), 8.0f / 30.0f);
  EXPECT_FLOAT_EQ(raster.at(0, features::kChannelSpeed, 223, 223), 8.0f / 30.0f);
}

}  // namespace
}  // namespace hoplan
