// hoplan info: which GL paths open on this machine, and what they offer.
#include <iostream>
#include <nlohmann/json.hpp>

#include "host/cli/commands.h"
#include "host/gl/context.h"
#include "host/gl/embedded_shader.h"

namespace hoplan::cli {
namespace {

nlohmann::json limits_json(const gl::Limits& l) {
  return {{"max_ssbo_size", l.max_ssbo_size},
          {"ssbo_offset_alignment", l.ssbo_offset_alignment},
          {"max_ssbo_bindings", l.max_ssbo_bindings},
          {"max_compute_ssbo_blocks", l.max_compute_ssbo_blocks},
          {"max_shared_memory", l.max_shared_memory},
          {"max_workgroup_size", {l.max_workgroup_size[0], l.max_workgroup_size[1], l.max_workgroup_size[2]}},
          {"max_workgroup_count", {l.max_workgroup_count[0], l.max_workgroup_count[1], l.max_workgroup_count[2]}},
          {"max_workgroup_invocations", l.max_workgroup_invocations},
          {"timer_bits", l.timer_bits},
          {"subgroup_size", l.subgroup_size}};
}

void print_context(const gl::ContextInfo& i) {
  const gl::Limits& l = i.limits;
  std::cout << "  opened     " << i.platform_detail << "\n"
            << "  vendor     " << i.vendor << "\n"
            << "  renderer   " << i.renderer << (i.software ? "  [software]" : "  [hardware]") << "\n"
            << "  version    " << i.version << "  (GLSL " << i.glsl_version << ")\n"
            << "  limits     max SSBO " << l.max_ssbo_size / (1024 * 1024) << " MiB, SSBO alignment "
            << l.ssbo_offset_alignment << " B, " << l.max_compute_ssbo_blocks << " compute SSBO blocks\n"
            << "             shared memory " << l.max_shared_memory << " B, workgroup size " << l.max_workgroup_size[0]
            << " x " << l.max_workgroup_size[1] << " x " << l.max_workgroup_size[2] << ", invocations "
            << l.max_workgroup_invocations << "\n"
            << "             workgroup count " << l.max_workgroup_count[0] << " x " << l.max_workgroup_count[1]
            << " x " << l.max_workgroup_count[2] << ", timer " << l.timer_bits << " bits, subgroup "
            << (l.subgroup_size ? std::to_string(l.subgroup_size) : std::string("n/a")) << "\n";
}

int run_info(const GlFlags& flags, bool json) {
  const gl::ContextOptions base = flags.options();
  std::vector<gl::Path> paths;
  if (base.path == gl::Path::Auto) {
    paths = {gl::Path::EglDevice, gl::Path::EglSurfaceless, gl::Path::OSMesa};
  } else {
    paths = {base.path};
  }
  nlohmann::json report = nlohmann::json::array();
  int opened = 0;
  std::string first;
  for (gl::Path p : paths) {
    gl::ContextOptions o = base;
    o.path = p;
    std::vector<std::string> attempts;
    nlohmann::json entry{{"path", gl::to_string(p)}};
    if (!json) std::cout << gl::to_string(p) << " (--gl-device " << gl::to_string(o.device) << ")\n";
    try {
      auto ctx = gl::Context::open(o, &attempts);
      const gl::ContextInfo& i = ctx->info();
      ++opened;
      if (first.empty()) first = gl::to_string(p);
      if (!json) print_context(i);
      entry.update({{"opened", true}, {"detail", i.platform_detail}, {"vendor", i.vendor}, {"renderer", i.renderer},
                    {"version", i.version}, {"glsl_version", i.glsl_version}, {"software", i.software},
                    {"limits", limits_json(i.limits)}});
    } catch (const gl::Unavailable&) {
      const std::string reason = attempts.empty() ? "unknown" : attempts.back();
      if (!json) std::cout << "  not opened: " << reason.substr(reason.find(": ") + 2) << "\n";
      entry.update({{"opened", false}, {"reason", reason.substr(reason.find(": ") + 2)}});
    }
    report.push_back(entry);
  }
  if (json) {
    std::cout << nlohmann::json{{"paths", report}, {"auto_picks", first}, {"shaders", gl::embedded_shaders().size()}}.dump(2)
              << "\n";
  } else {
    std::cout << "\n" << gl::embedded_shaders().size() << " embedded shaders; ";
    if (opened) {
      std::cout << "--gl auto opens " << first << "\n";
    } else {
      std::cout << "no GL context opened: GLSL kernels are unavailable, the CPU kernels still run\n";
    }
  }
  return opened ? 0 : 1;
}

}  // namespace

void add_info(CLI::App& app) {
  auto* cmd = app.add_subcommand("info", "Report each headless GL path: opened or why not, renderer, limits");
  auto flags = std::make_shared<GlFlags>();
  auto json = std::make_shared<bool>(false);
  flags->add_to(*cmd);
  cmd->add_flag("--json", *json, "Print the report as JSON");
  cmd->callback([flags, json] {
    const int rc = run_info(*flags, *json);
    if (rc != 0) throw CLI::RuntimeError(rc);
  });
}

}  // namespace hoplan::cli
