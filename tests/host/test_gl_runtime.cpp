// The headless GL runtime: every path that exists opens, limits are queried, the
// program cache compiles once, buffers round-trip, dispatch stays in bounds, timers run.
#include <gtest/gtest.h>

#include <cstdio>
#include <cstdlib>

#include "host/gl/embedded_shader.h"
#include "host/features/demo_scene.h"
#include "host/gl/timer.h"
#include "host/ops/raster_op.h"
#include "tests/support/gl_fixture.h"

namespace hoplan {
namespace {

TEST(GlRuntime, SharedContextIsGl43CoreWithSaneLimits) {
  HOPLAN_REQUIRE_GL(rt);
  const gl::ContextInfo& i = rt->info();
  EXPECT_TRUE(i.major > 4 || (i.major == 4 && i.minor >= 3)) << i.version;
  const gl::Limits& l = i.limits;
  // GL 4.3 minimums (ARB_compute_shader, ARB_shader_storage_buffer_object).
  EXPECT_GE(l.max_ssbo_size, 1 << 24);
  EXPECT_GE(l.max_shared_memory, 32768);
  EXPECT_GE(l.max_workgroup_invocations, 1024);
  EXPECT_GE(l.max_workgroup_size[2], 64);
  EXPECT_GE(l.max_workgroup_count[0], 65535);
  EXPECT_GE(l.max_compute_ssbo_blocks, 8);
  EXPECT_GT(l.ssbo_offset_alignment, 0);
  EXPECT_LE(l.ssbo_offset_alignment, 256);
  const auto ls = rt->local_size_2d(16);
  EXPECT_LE(ls[0] * ls[1], l.max_workgroup_invocations);
}

// Each path is opened in its own child process, as a user would run `hoplan info --gl P`:
// drivers keep per-process state, and this is what the info command reports.
TEST(GlRuntime, EveryMesaPathOpensOnThisMachine) {
  for (const char* path : {"egl-device", "egl-surfaceless", "osmesa"}) {
    const std::string cmd = std::string(HOPLAN_CLI) + " info --gl " + path + " 2>&1";
    std::string output;
    FILE* pipe = popen(cmd.c_str(), "r");
    ASSERT_NE(pipe, nullptr);
    char buf[1024];
    while (std::size_t n = std::fread(buf, 1, sizeof buf, pipe)) output.append(buf, n);
    const int status = pclose(pipe);
    EXPECT_EQ(status, 0) << "hoplan info --gl " << path << " did not open a context:\n" << output;
    EXPECT_NE(output.find("opened "), std::string::npos) << output;
  }
}

TEST(GlRuntime, HardwareRequestOnSoftwareOnlyMachineFailsWithReason) {
  HOPLAN_REQUIRE_GL(rt);
  if (!rt->info().software) return;  // a hardware GPU is present: nothing to refuse
  gl::ContextOptions o;
  o.path = gl::Path::EglSurfaceless;
  o.device = gl::DeviceKind::Gpu;
  try {
    gl::Context::open(o);
    FAIL() << "opened a context for --gl-device gpu on a software-only machine";
  } catch (const gl::Unavailable& e) {
    EXPECT_NE(std::string(e.what()).find("is software, but --gl-device gpu"), std::string::npos) << e.what();
  }
}

TEST(GlRuntime, OptionsParseAndRejectBadValues) {
  EXPECT_EQ(gl::parse_path("osmesa"), gl::Path::OSMesa);
  EXPECT_EQ(gl::parse_device("gpu"), gl::DeviceKind::Gpu);
  EXPECT_THROW(gl::parse_path("glx"), std::invalid_argument);
  EXPECT_THROW(gl::parse_device("tpu"), std::invalid_argument);
}

TEST(GlRuntime, ProgramCacheCompilesEachVariantOnce) {
  HOPLAN_REQUIRE_GL(rt);
  auto& cache = rt->programs();
  const int before = cache.compilations();
  const auto& a = cache.get("raster", {3, 5, 1}, {{"SAMPLES", "1"}});  // a variant no other test uses
  EXPECT_EQ(cache.compilations(), before + 1);
  const auto& b = cache.get("raster", {3, 5, 1}, {{"SAMPLES", "1"}});
  EXPECT_EQ(&a, &b);
  EXPECT_EQ(cache.compilations(), before + 1);
  cache.get("raster", {5, 3, 1}, {{"SAMPLES", "1"}});  // another local size: another program
  cache.get("raster", {3, 5, 1}, {{"SAMPLES", "2"}});  // another define: another program
  EXPECT_EQ(cache.compilations(), before + 3);
  EXPECT_NE(a.label.find("raster[3x5x1,SAMPLES=1]"), std::string::npos) << a.label;
  EXPECT_THROW(cache.get("no_such_shader", {1, 1, 1}), std::runtime_error);
}

TEST(GlRuntime, CompileErrorsPointAtOriginalFileAndLine) {
  HOPLAN_REQUIRE_GL(rt);
  // A shader with a type error only the driver sees (glslang would reject it too, but
  // this one never went through the build): line 3 of "broken.comp".
  static const char* files[] = {"broken.comp"};
  static const std::uint16_t line_file[] = {0, 0, 0, 0};
  static const std::uint32_t line_number[] = {1, 2, 3, 4};
  const gl::EmbeddedShader broken{"broken",
                                  "#version 430\nlayout(local_size_x = 1) in;\nvoid main() { int x = vec3(1.0); }\n\n",
                                  files, line_file, line_number, 4};
  const std::string log = "0:3(19): error: initializer of type vec3 cannot be assigned to variable of type int";
  EXPECT_EQ(gl::map_driver_log(broken, log),
            "shaders/broken.comp:3: error: initializer of type vec3 cannot be assigned to variable of type int\n");
  EXPECT_EQ(gl::map_driver_log(broken, "0(3) : error C1068: too much data in type constructor"),
            "shaders/broken.comp:3: error C1068: too much data in type constructor\n");
  // The composed source keeps driver line numbers equal to the embedded ones.
  const std::string composed = gl::ProgramCache::compose_source(broken, {1, 1, 1}, {{"A", "1"}});
  EXPECT_NE(composed.find("#define A 1\n#line 2\nlayout"), std::string::npos) << composed;
}

TEST(GlRuntime, BuffersRoundTripFloatAndBytes) {
  HOPLAN_REQUIRE_GL(rt);
  std::vector<float> f(1000);
  for (std::size_t i = 0; i < f.size(); ++i) f[i] = static_cast<float>(i) * 0.5f - 7.0f;
  gl::GpuTensor t;
  t.upload_f32(f.data(), {1, 10, 10, 10});
  std::vector<float> back(1000, 0.0f);
  t.download_f32(back.data());
  EXPECT_EQ(back, f);
  std::vector<std::uint8_t> u(37);
  for (std::size_t i = 0; i < u.size(); ++i) u[i] = static_cast<std::uint8_t>(i * 7);
  gl::GpuTensor b;
  b.upload_u8(u.data(), {1, 1, 1, 37});
  EXPECT_EQ(b.bytes(), 40u);  // padded to whole uints
  std::vector<std::uint8_t> ub(37, 0);
  b.download_u8(ub.data());
  EXPECT_EQ(ub, u);
  EXPECT_THROW(t.download_u8(ub.data()), std::logic_error);
  gl::Buffer big(16);
  EXPECT_THROW(big.upload(f.data(), 64), std::out_of_range);
  EXPECT_THROW(big.bind(0, 8), std::runtime_error);  // over the (pretend) SSBO limit
}

TEST(GlRuntime, DispatchStaysInsideItsOutput) {
  HOPLAN_REQUIRE_GL(rt);
  // A 13 x 7 output with 16 x 16 workgroups: most invocations fall outside it. The
  // buffer is first sized and zeroed for 64 x 64; everything past the 91 output floats
  // must still be zero after the small dispatch.
  kernels::RasterScene s;
  s.boxes.push_back({{0, 0}, 0.0, 1000.0, 1000.0, 0, 1.0f});
  const auto big = kernels::prepare_raster({}, kernels::GridSpec{64, 64, 1.0, 0.0, 0.0}, 1, kernels::Coverage::Hard);
  const auto small = kernels::prepare_raster(s, kernels::GridSpec{13, 7, 1.0, 0.0, 0.0}, 1, kernels::Coverage::Hard);
  ops::RasterOp op(testing::shared_gl_device());
  op.gl_upload(big, true);
  op.gl_upload(small, false);
  op.gl_dispatch(small);
  std::vector<float> all(64 * 64, -1.0f);
  op.gl_raster_buffer().download(all.data(), all.size() * sizeof(float));
  for (std::size_t i = 0; i < all.size(); ++i) ASSERT_EQ(all[i], i < 91 ? 1.0f : 0.0f) << "element " << i;
}

TEST(GlRuntime, TimestampTimerMeasuresWork) {
  HOPLAN_REQUIRE_GL(rt);
  if (rt->limits().timer_bits == 0) {
    ADD_FAILURE() << "GL_QUERY_COUNTER_BITS is 0: no GPU timer on this GL";
    return;
  }
  ASSERT_TRUE(gl::GpuTimer::available());
  const kernels::PreparedRaster p =
      kernels::prepare_raster(features::make_benchmark_scene(1), kernels::kRasterGrid, 6, kernels::Coverage::AntiAlias4);
  ops::RasterOp op(testing::shared_gl_device());
  op.gl_upload(p, true);
  gl::GpuTimer timer;
  timer.start();
  op.gl_dispatch(p);
  timer.stop();
  const double ns = timer.elapsed_ns();
  EXPECT_GT(ns, 0.0);
  EXPECT_LT(ns, 60e9);
}

}  // namespace
}  // namespace hoplan
