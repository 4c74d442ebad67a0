// .safetensors: round trip, F16/BF16 conversion, and one clear error per bad file.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>

#include "host/nn/network.h"
#include "host/nn/safetensors.h"

namespace hoplan::nn {
namespace {

std::string temp_path(const std::string& name) {
  return (std::filesystem::temp_directory_path() / ("hoplan_st_" + std::to_string(::getpid()) + "_" + name)).string();
}

// A file from a raw header and data section, as another writer would produce it.
void write_raw(const std::string& path, const std::string& header, const std::vector<std::uint8_t>& data,
               std::uint64_t claimed_len = 0) {
  std::ofstream f(path, std::ios::binary);
  const std::uint64_t n = claimed_len ? claimed_len : header.size();
  for (int i = 0; i < 8; ++i) f.put(static_cast<char>((n >> (8 * i)) & 0xff));
  f << header;
  f.write(reinterpret_cast<const char*>(data.data()), static_cast<std::streamsize>(data.size()));
}

std::string error_of(const std::string& path, const std::function<void(const SafeTensors&)>& use = {}) {
  try {
    SafeTensors st = SafeTensors::open(path);
    if (use) use(st);
  } catch (const SafetensorsError& e) {
    return e.what();
  }
  return "no error";
}

TEST(Safetensors, RoundTripF32) {
  const std::string p = temp_path("rt.safetensors");
  write_safetensors(p, {{"conv1.weight", {{2, 1, 1, 3}, {1, 2, 3, 4, 5, 6}}}, {"fc.bias", {{2}, {-1.5f, 0.25f}}}},
                    {{"format", "pt"}});
  const SafeTensors st = SafeTensors::open(p);
  EXPECT_EQ(st.names(), (std::vector<std::string>{"conv1.weight", "fc.bias"}));
  EXPECT_EQ(st.metadata().at("format"), "pt");
  const FloatArray w = st.read("conv1.weight");
  EXPECT_EQ(w.shape, (std::vector<std::int64_t>{2, 1, 1, 3}));
  EXPECT_EQ(w.data, (std::vector<float>{1, 2, 3, 4, 5, 6}));
  EXPECT_NO_THROW(st.check({{"conv1.weight", {2, 1, 1, 3}}, {"fc.bias", {2}}}));
  std::filesystem::remove(p);
}

TEST(Safetensors, HalfAndBfloat16ReadAsFloat) {
  EXPECT_EQ(half_to_float(0x3C00), 1.0f);
  EXPECT_EQ(half_to_float(0xC100), -2.5f);
  EXPECT_EQ(half_to_float(0x7BFF), 65504.0f);
  EXPECT_EQ(half_to_float(0x0001), std::ldexp(1.0f, -24));  // smallest subnormal
  EXPECT_TRUE(std::isinf(half_to_float(0x7C00)));
  EXPECT_TRUE(std::isnan(half_to_float(0x7E00)));
  EXPECT_EQ(bfloat16_to_float(0x3F80), 1.0f);
  EXPECT_EQ(bfloat16_to_float(0xC020), -2.5f);
  const std::string p = temp_path("half.safetensors");
  write_raw(p, R"({"a":{"dtype":"F16","shape":[2],"data_offsets":[0,4]},"b":{"dtype":"BF16","shape":[1],"data_offsets":[4,6]}})",
            {0x00, 0x3C, 0x00, 0xC1, 0x80, 0x3F});
  const SafeTensors st = SafeTensors::open(p);
  EXPECT_EQ(st.read("a").data, (std::vector<float>{1.0f, -2.5f}));
  EXPECT_EQ(st.read("b").data, (std::vector<float>{1.0f}));
  std::filesystem::remove(p);
}

TEST(Safetensors, BadFilesGetOneClearError) {
  const std::string p = temp_path("bad.safetensors");
  { std::ofstream(p) << "abc"; }
  EXPECT_NE(error_of(p).find("shorter than the 8-byte header length"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", {0, 0, 0, 0}, 5000);
  EXPECT_NE(error_of(p).find("header length 5000 exceeds"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":[2],"data_offsets":[0,8]}})", {0, 0, 0, 0});  // data truncated
  EXPECT_NE(error_of(p).find("tensor 'a': data_offsets [0, 8] lie outside the 4-byte data section"), std::string::npos)
      << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":[3],"data_offsets":[0,8]}})", std::vector<std::uint8_t>(8));
  EXPECT_NE(error_of(p).find("shape [3] of F32 needs 12 bytes"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"Q4","shape":[1],"data_offsets":[0,1]}})", std::vector<std::uint8_t>(1));
  EXPECT_NE(error_of(p).find("unknown dtype"), std::string::npos) << error_of(p);
  write_raw(p, R"({not json)", {});
  EXPECT_NE(error_of(p).find("header is not valid JSON"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"I64","shape":[1],"data_offsets":[0,8]}})", std::vector<std::uint8_t>(8));
  EXPECT_NE(error_of(p, [](const SafeTensors& s) { s.read("a"); }).find("weights must be F32, F16 or BF16"),
            std::string::npos);
  // NaN and Inf are named by tensor.
  write_safetensors(p, {{"layer1.0.conv1.weight", {{2}, {1.0f, NAN}}}});
  EXPECT_NE(error_of(p, [](const SafeTensors& s) { s.read("layer1.0.conv1.weight"); })
                .find("tensor 'layer1.0.conv1.weight' holds NaN at flat index 1"),
            std::string::npos);
  // Missing, unexpected and wrongly shaped tensors, all in one message.
  write_safetensors(p, {{"conv1.weight", {{1, 3}, {1, 2, 3}}}, {"extra", {{1}, {0}}}});
  const std::string msg = error_of(p, [](const SafeTensors& s) {
    s.check({{"conv1.weight", {3, 1}}, {"bn1.weight", {64}}});
  });
  EXPECT_NE(msg.find("missing tensors:\n  bn1.weight [64]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("unexpected tensors:\n  extra [1]"), std::string::npos) << msg;
  EXPECT_NE(msg.find("wrongly shaped tensors:\n  conv1.weight: [1, 3], expected [3, 1]"), std::string::npos) << msg;
  std::filesystem::remove(p);
  EXPECT_NE(error_of(p).find("cannot open"), std::string::npos);
}

// Sizes in overflow-checked arithmetic: [2^62, 4] of F32 would wrap to 0 bytes and pass
// the size check with an empty data section; a zero-element tensor reads as empty.
TEST(Safetensors, HugeShapesAreRefusedAndEmptyTensorsRead) {
  const std::string p = temp_path("huge.safetensors");
  write_raw(p, R"({"a":{"dtype":"F32","shape":[4611686018427387904,4],"data_offsets":[0,0]}})", {});
  EXPECT_NE(error_of(p).find("tensor 'a': shape [4611686018427387904, 4] is too large to address"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":[4611686018427387904],"data_offsets":[0,0]}})", {});  // x 4 bytes wraps
  EXPECT_NE(error_of(p).find("too large to address"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":"big","data_offsets":[0,0]}})", {});
  EXPECT_NE(error_of(p).find("shape must be an array"), std::string::npos) << error_of(p);
  write_raw(p, R"({"a":{"dtype":"F32","shape":[0,4],"data_offsets":[0,0]}})", {});
  EXPECT_EQ(error_of(p, [](const SafeTensors& s) {
              const FloatArray a = s.read("a");
              if (!a.data.empty() || a.shape != std::vector<std::int64_t>{0, 4}) throw SafetensorsError("wrong empty tensor");
            }),
            "no error");
  std::filesystem::remove(p);
}

// A BatchNorm with a negative running variance: the message names the file, the tensor and
// the channel (it named neither before).
TEST(Safetensors, NegativeRunningVarNamesFileAndTensor) {
  const NetworkConfig net = network_preset("hoplan-r18-small");
  auto w = random_weights(net, 3);
  ASSERT_TRUE(w.count("bn1.running_var"));
  w["bn1.running_var"].data[5] = -0.5f;
  const std::string p = temp_path("negvar.safetensors");
  write_safetensors(p, w);
  try {
    (void)Network::from_file(net, p, ops::ComputeDevice());
    FAIL() << "loaded";
  } catch (const SafetensorsError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find(p), std::string::npos) << m;
    EXPECT_NE(m.find("tensor 'bn1.running_var'"), std::string::npos) << m;
    EXPECT_NE(m.find("channel 5"), std::string::npos) << m;
  }
  std::filesystem::remove(p);
}

}  // namespace
}  // namespace hoplan::nn
