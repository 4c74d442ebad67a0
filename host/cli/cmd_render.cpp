// hoplan render: the 6-channel raster of a scenario at one iteration, as a picture.
#include <iostream>

#include "host/cli/commands.h"
#include "host/features/raster_features.h"
#include "host/gl/runtime.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/report/png.h"
#include "host/report/raster_image.h"
#include "host/tensor/npy.h"

namespace hoplan::cli {
namespace {

struct RenderArgs {
  std::string dir, token, type, out, npy, backend = "cpu";
  int index = 0;
  int iteration = 0;
  bool expert_future = false;
  GlFlags gl;
};

void run_render(const RenderArgs& a) {
  const nuplan::Dataset d = nuplan::open_dataset(a.dir);
  nuplan::ScenarioFilter filter = nuplan::ScenarioFilter::challenge();
  if (!a.type.empty()) filter.types = {a.type};
  if (!a.token.empty()) filter.tokens = {a.token};
  const auto refs = nuplan::find_scenarios(d, filter);
  if (refs.empty()) throw std::invalid_argument(a.dir + ": no scenario matches (token '" + a.token + "', type '" + a.type + "')");
  if (a.index < 0 || a.index >= static_cast<int>(refs.size()))
    throw std::invalid_argument("--index " + std::to_string(a.index) + " is out of range: " + std::to_string(refs.size()) + " scenarios match");
  const auto& ref = refs[static_cast<size_t>(a.index)];
  const nuplan::LogReader log(ref.db_path);
  const scene::Scenario s = nuplan::load_scenario(log, ref);
  if (a.iteration < 0 || a.iteration >= static_cast<int>(s.frames.size()))
    throw std::invalid_argument("--iteration " + std::to_string(a.iteration) + " is out of range 0.." + std::to_string(s.frames.size() - 1));
  const scene::Map map(nuplan::read_map(d.maps_root, s.map_location));

  std::string note;
  const ops::ComputeDevice device = ops::ComputeDevice::open(ops::parse_backend(a.backend), a.gl.options(), &note);
  if (!note.empty()) std::cout << note << "\n";
  features::FeatureBuilder builder(device);
  Tensor raster;
  builder.build(map, features::feature_input(s, a.iteration), raster);
  report::RgbImage img = report::raster_picture(raster);
  // The ego highlighted (a bright outline), and the expert's next 8 s as magenta dots.
  const kernels::GridSpec& g = kernels::kRasterGrid;
  const scene::Pose ego = s.at(a.iteration).ego.rear_axle;
  auto dot = [&](scene::Point world, const std::uint8_t rgb[3], int r) {
    const scene::Point uv = g.to_pixel(scene::to_local(ego, world));
    const int cx = static_cast<int>(uv.x * 2), cy = static_cast<int>(uv.y * 2);
    for (int y = cy - r; y <= cy + r; ++y)
      for (int x = cx - r; x <= cx + r; ++x)
        if (x >= 0 && y >= 0 && x < g.cols * 2 && y < g.rows * 2) std::copy(rgb, rgb + 3, img.at(x, y));
  };
  if (a.expert_future) {
    const std::uint8_t magenta[3] = {255, 40, 220};
    std::vector<const scene::Frame*> future;
    for (size_t k = static_cast<size_t>(a.iteration) + 1; k < s.frames.size(); ++k) future.push_back(&s.frames[k]);
    for (const auto& f : s.future) future.push_back(&f);
    for (size_t k = 0; k < future.size() && k < 80; ++k) dot(future[k]->ego.rear_axle.point(), magenta, k % 5 == 4 ? 2 : 1);
  }
  const std::uint8_t white[3] = {255, 255, 255};
  dot(ego.point(), white, 2);
  report::write_png(a.out, img);
  std::cout << "scenario " << s.token << " (" << s.type << ", log " << s.log_name << ") iteration " << a.iteration << " of "
            << s.frames.size() << ": " << builder.last_scene().polygons.size() << " polygons, " << builder.last_scene().polylines.size()
            << " polylines, " << builder.last_scene().boxes.size() << " boxes\nwrote " << a.out
            << " (composite: road grey, route blue, baselines white, agents orange, ego green"
            << (a.expert_future ? ", expert future magenta" : "") << "; then the six channels)\n";
  if (!a.npy.empty()) {
    save_npy(a.npy, raster);
    std::cout << "wrote " << a.npy << "\n";
  }
}

}  // namespace

void add_render(CLI::App& app) {
  auto* cmd = app.add_subcommand("render", "Draw the 6-channel raster of a scenario at an iteration");
  auto a = std::make_shared<RenderArgs>();
  cmd->add_option("dir", a->dir, "Dataset directory (maps/ and data/)")->required();
  cmd->add_option("--token", a->token, "Scenario token (the tagged lidar_pc)");
  cmd->add_option("--type", a->type, "Scenario type (the first match, or --index)");
  cmd->add_option("--index", a->index, "Which of the matching scenarios (0-based)");
  cmd->add_option("--iteration", a->iteration, "Iteration (0 = 3 s before the tag, 10 Hz)");
  cmd->add_option("--out", a->out, "PNG to write")->required();
  cmd->add_option("--npy", a->npy, "Also write the raster [1, 6, 224, 224] as .npy");
  cmd->add_flag("--expert-future", a->expert_future, "Draw the expert's next 8 s");
  cmd->add_option("--backend", a->backend, "cpu | gl | auto (the raster kernel's device)");
  a->gl.add_to(*cmd);
  cmd->callback([a] { run_render(*a); });
}

}  // namespace hoplan::cli
