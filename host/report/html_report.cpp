#include "host/report/html_report.h"

#include "host/io/atomic_file.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "host/features/raster_features.h"
#include "host/nuplan/map_io.h"
#include "host/nuplan/scenarios.h"
#include "host/report/png.h"
#include "host/report/raster_image.h"
#include "host/scene/vehicle.h"
#include "host/eval/runner.h"

namespace hoplan::report {

namespace fs = std::filesystem;

namespace {

std::string esc(const std::string& s) {
  std::string o;
  for (char c : s) o += c == '<' ? "&lt;" : c == '>' ? "&gt;" : c == '&' ? "&amp;" : std::string(1, c);
  return o;
}

// Markdown tables (as write_tables makes them) to HTML.
std::string markdown_to_html(const std::string& md) {
  std::istringstream in(md);
  std::ostringstream out;
  std::string line;
  bool in_table = false, header = false;
  while (std::getline(in, line)) {
    if (!line.empty() && line[0] == '|') {
      if (line.find("---") != std::string::npos) continue;
      if (!in_table) out << "<table>", in_table = true, header = true;
      out << "<tr>";
      std::string cell;
      std::istringstream cells(line.substr(1));
      while (std::getline(cells, cell, '|')) {
        const auto a = cell.find_first_not_of(' '), b = cell.find_last_not_of(' ');
        out << (header ? "<th>" : "<td>") << esc(a == std::string::npos ? "" : cell.substr(a, b - a + 1)) << (header ? "</th>" : "</td>");
      }
      out << "</tr>\n";
      header = false;
      continue;
    }
    if (in_table) out << "</table>\n", in_table = false;
    if (line.rfind("## ", 0) == 0) out << "<h2>" << esc(line.substr(3)) << "</h2>\n";
    else if (line.rfind("# ", 0) == 0) out << "<h1>" << esc(line.substr(2)) << "</h1>\n";
    else if (line.rfind("- ", 0) == 0) out << "<li>" << esc(line.substr(2)) << "</li>\n";
    else if (!line.empty()) {
      std::string t = esc(line);
      for (size_t p; (p = t.find("**")) != std::string::npos;) t.replace(p, 2, t.find("**", p + 2) != std::string::npos ? "<b>" : "</b>");
      out << "<p>" << t << "</p>\n";
    }
  }
  if (in_table) out << "</table>\n";
  return out.str();
}

// A line chart: series over time with horizontal bound lines.
std::string svg_chart(const std::string& title, const std::vector<double>& t, const std::vector<std::pair<std::string, std::vector<double>>>& series,
                      const std::vector<std::pair<std::string, double>>& bounds, double y_lo, double y_hi) {
  const int W = 560, H = 170, L = 40, B = 20;
  std::ostringstream o;
  o << "<svg width='" << W << "' height='" << H + 20 << "' style='background:#fff;border:1px solid #ccc'><text x='" << L << "' y='14' font-size='12'>"
    << esc(title) << "</text>";
  const double t0 = t.empty() ? 0 : t.front(), t1 = t.empty() ? 1 : std::max(t.back(), t0 + 1e-6);
  auto X = [&](double v) { return L + (W - L - 10) * (v - t0) / (t1 - t0); };
  auto Y = [&](double v) { return 20 + (H - B) * (1.0 - (std::clamp(v, y_lo, y_hi) - y_lo) / (y_hi - y_lo)); };
  for (double g : {y_lo, 0.5 * (y_lo + y_hi), y_hi})
    o << "<text x='2' y='" << Y(g) + 4 << "' font-size='10'>" << eval::fixed_decimals(g, 1) << "</text><line x1='" << L << "' x2='" << W - 10 << "' y1='" << Y(g)
      << "' y2='" << Y(g) << "' stroke='#eee'/>";
  for (const auto& [name, v] : bounds)
    o << "<line x1='" << L << "' x2='" << W - 10 << "' y1='" << Y(v) << "' y2='" << Y(v) << "' stroke='#d33' stroke-dasharray='4 3'/><text x='" << W - 120
      << "' y='" << Y(v) - 2 << "' font-size='10' fill='#d33'>" << esc(name) << "</text>";
  const char* colours[] = {"#1f6fd1", "#e68a00", "#2a9d3a"};
  int c = 0;
  for (const auto& [name, v] : series) {
    o << "<polyline fill='none' stroke='" << colours[c % 3] << "' stroke-width='1.5' points='";
    for (size_t i = 0; i < v.size() && i < t.size(); ++i)
      if (std::isfinite(v[i])) o << X(t[i]) << "," << Y(v[i]) << " ";
    o << "'/><text x='" << L + 10 + 110 * c << "' y='" << H + 16 << "' font-size='11' fill='" << colours[c % 3] << "'>" << esc(name) << "</text>";
    ++c;
  }
  o << "</svg>";
  return o.str();
}

// A statistic as the tables print it; the JSON's +-1e300 stands for an infinity.
std::string statistic(double v) {
  if (std::abs(v) >= 1e300) return v > 0 ? "inf" : "-inf";
  return eval::fixed_decimals(v, 4);
}

// Each stage of a learned planner's step (median, p90, max over the steps), from the
// scenario files' "planner_stages_s"; `all` accumulates them for the run's table.
using StageTimes = std::vector<std::pair<std::string, std::vector<double>>>;
void add_stages(const nlohmann::json& stages, StageTimes& all) {
  for (const auto& st : stages) {
    const std::string name = st.at("stage");
    auto it = std::find_if(all.begin(), all.end(), [&](const auto& e) { return e.first == name; });
    if (it == all.end()) it = all.insert(all.end(), {name, {}});
    for (const auto& x : st.at("seconds")) it->second.push_back(x.get<double>());
  }
}
std::string stage_table(const StageTimes& stages) {
  auto quantile = [](std::vector<double> v, double q) {
    if (v.empty()) return 0.0;
    std::sort(v.begin(), v.end());
    return v[static_cast<std::size_t>(q * static_cast<double>(v.size() - 1))];
  };
  std::ostringstream o;
  o << "<table><tr><th>stage</th><th>median ms</th><th>p90 ms</th><th>max ms</th><th>steps</th></tr>";
  std::vector<double> total;
  for (const auto& [name, v] : stages) {
    o << "<tr><td>" << esc(name) << "</td><td>" << eval::fixed_decimals(1e3 * quantile(v, 0.5), 2) << "</td><td>"
      << eval::fixed_decimals(1e3 * quantile(v, 0.9), 2) << "</td><td>" << eval::fixed_decimals(1e3 * quantile(v, 1.0), 2) << "</td><td>" << v.size()
      << "</td></tr>";
    if (total.empty()) total.assign(v.size(), 0.0);
    for (std::size_t i = 0; i < v.size() && i < total.size(); ++i) total[i] += v[i];
  }
  o << "<tr><th>step</th><th>" << eval::fixed_decimals(1e3 * quantile(total, 0.5), 2) << "</th><th>" << eval::fixed_decimals(1e3 * quantile(total, 0.9), 2)
    << "</th><th>" << eval::fixed_decimals(1e3 * quantile(total, 1.0), 2) << "</th><th>" << total.size() << "</th></tr></table>";
  return o.str();
}

std::vector<double> numbers(const nlohmann::json& a, double null_value) {
  std::vector<double> v;
  for (const auto& x : a) v.push_back(x.is_null() ? null_value : x.get<double>());
  return v;
}

const char* kStyle =
    "<style>body{font-family:sans-serif;margin:20px;max-width:1300px}table{border-collapse:collapse;margin:8px 0;display:block;overflow-x:auto;max-width:100%}"
    "td,th{border:1px solid #ccc;padding:3px 5px;font-size:11px;text-align:right}th{white-space:normal;max-width:110px}th{background:#f0f0f0}td:first-child{text-align:left}"
    ".fail{color:#c00}</style>";

}  // namespace

std::string write_html_report(const ReportOptions& o) {
  const fs::path run(o.run_dir);
  const fs::path out = run / "report";
  fs::create_directories(out);
  const std::string summary = eval::write_tables({o.run_dir}, o.run_dir);
  std::string scenarios_dir;
  if (std::ifstream rj(run / "run.json"); rj) {
    nlohmann::json j;
    rj >> j;
    scenarios_dir = j.value("scenarios_dir", "");
  }
  std::unique_ptr<nuplan::Dataset> dataset;
  if (!scenarios_dir.empty() && fs::is_directory(scenarios_dir)) dataset = std::make_unique<nuplan::Dataset>(nuplan::open_dataset(scenarios_dir));
  std::map<std::string, std::unique_ptr<scene::Map>> maps;
  std::map<std::string, nuplan::ScenarioRef> refs;
  if (dataset) {
    nuplan::ScenarioFilter all;
    for (const auto& r : nuplan::find_scenarios(*dataset, all)) refs.emplace(r.token, r);
  }

  std::ostringstream index;
  index << "<html><head><meta charset='utf-8'><title>hoplan run " << esc(o.run_dir) << "</title>" << kStyle << "</head><body>";
  index << markdown_to_html(summary);
  index << "<h2>Scenario runs</h2><table><tr><th>challenge</th><th>planner</th><th>scenario type</th><th>token</th><th>score</th><th>status</th></tr>";
  std::set<std::string> types_with_playback;
  int playbacks = 0;
  StageTimes run_stages;
  int run_fallbacks = 0;
  std::vector<fs::path> files;
  for (const auto& e : fs::recursive_directory_iterator(run / "scenarios"))
    if (e.is_regular_file() && e.path().extension() == ".json") files.push_back(e.path());
  std::sort(files.begin(), files.end());
  for (const auto& f : files) {
    nlohmann::json j;
    std::ifstream(f) >> j;
    const std::string challenge = j["challenge"], planner = j["planner"], type = j["scenario_type"], token = j["token"];
    const std::string page = challenge + "_" + planner + "_" + token + ".html";
    const bool ok = j["succeeded"];
    index << "<tr><td>" << challenge << "</td><td>" << planner << "</td><td>" << type << "</td><td><a href='" << page << "'>" << token << "</a></td><td>"
          << eval::fixed_decimals(j["score"].get<double>(), 4) << "</td><td" << (ok ? ">ok" : " class='fail'>" + esc(j["failure"].get<std::string>())) << "</td></tr>\n";
    std::ostringstream p;
    p << "<html><head><meta charset='utf-8'><title>" << token << "</title>" << kStyle << "</head><body><p><a href='index.html'>back</a></p>";
    p << "<h1>" << esc(type) << " — " << token << "</h1><p>" << challenge << ", planner " << planner << ", log " << esc(j["log_name"].get<std::string>())
      << ", score <b>" << eval::fixed_decimals(j["score"].get<double>(), 4) << "</b>" << (ok ? "" : " — <span class='fail'>" + esc(j["failure"].get<std::string>()) + "</span>")
      << "</p>";
    if (j.contains("metric_scores")) {
      p << "<table><tr><th>metric</th><th>score</th><th>statistics</th></tr>";
      for (const auto& [name, score] : j["metric_scores"].items()) {
        p << "<tr><td>" << name << "</td><td>" << (score.is_null() ? "-" : eval::fixed_decimals(score.get<double>(), 4)) << "</td><td>";
        if (j["statistics"].contains(name))
          for (const auto& [k, v] : j["statistics"][name].items()) p << esc(k) << "=" << statistic(v.get<double>()) << " ";
        p << "</td></tr>";
      }
      p << "</table>";
    }
    if (j.contains("planner_stages_s")) {
      StageTimes st;
      add_stages(j["planner_stages_s"], st);
      add_stages(j["planner_stages_s"], run_stages);
      p << "<h2>Planner step, by stage</h2>" << stage_table(st);
      const auto& fb = j["planner_fallbacks"];
      run_fallbacks += static_cast<int>(fb.size());
      p << "<p>" << fb.size() << " steps fell back";
      for (std::size_t q = 0; q < fb.size() && q < 10; ++q)
        p << (q ? "; " : ": ") << "iteration " << fb[q]["iteration"].get<int>() << " " << esc(fb[q]["reason"].get<std::string>());
      p << (fb.size() > 10 ? "; ..." : "") << "</p>";
    }
    // The planner's own step pictures (hoplan simulate --step-pictures N).
    if (const fs::path dir = run / "pictures" / challenge / planner / token; fs::is_directory(dir)) {
      std::vector<std::pair<int, std::string>> steps;
      for (const auto& e : fs::directory_iterator(dir)) {
        const std::string n = e.path().filename().string();
        if (n.rfind("step_", 0) == 0 && e.path().extension() == ".png") steps.emplace_back(std::stoi(n.substr(5)), n);
      }
      std::sort(steps.begin(), steps.end());
      if (!steps.empty()) {
        const std::string rel = "../pictures/" + challenge + "/" + planner + "/" + token + "/";
        p << "<h2>Planner steps</h2><p>The planner's view at iteration <span id='pi'>" << steps.front().first
          << "</span>: drivable route grey, objects blue, ego white, collision map yellow, heatmap red, tau^ grey, final plan green "
             "(forward up; 20 m behind to 120 m ahead).</p><input type='range' min='0' max='"
          << steps.size() - 1 << "' value='0' style='width:600px' oninput=\"document.getElementById('pf').src=P[this.value][1];"
          << "document.getElementById('pi').textContent=P[this.value][0]\"><br><img id='pf' src='" << rel << steps.front().second << "'><script>var P=[";
        for (std::size_t q = 0; q < steps.size(); ++q) p << (q ? "," : "") << "[" << steps[q].first << ",'" << rel << steps[q].second << "']";
        p << "];</script>";
      }
    }
    if (j.contains("series")) {
      const auto& s = j["series"];
      const auto t = numbers(s["time_s"], 0.0);
      p << "<div>" << svg_chart("speed [m/s] and speed limit", t, {{"speed", numbers(s["speed"], NAN)}, {"limit", numbers(s["speed_limit"], NAN)}}, {}, 0.0, 20.0);
      p << svg_chart("time to collision [s] (capped at 5)", t, {{"TTC", numbers(s["ttc"], 5.0)}}, {{"0.95 s", 0.95}}, 0.0, 5.0) << "</div><div>";
      p << svg_chart("longitudinal acceleration [m/s^2]", t, {{"a_lon", numbers(s["a_lon"], NAN)}}, {{"2.40", 2.40}, {"-4.05", -4.05}}, -5.0, 3.0);
      p << svg_chart("corner off the drivable area (1 = yes)", t, {{"off", numbers(s["corner_off_drivable"], 0.0)}}, {}, 0.0, 1.0) << "</div>";
    }
    // BEV playback for the first runs of each type.
    const bool want = playbacks < o.max_playbacks && !types_with_playback.count(challenge + type) && j.contains("ego") && refs.count(token);
    if (want) {
      types_with_playback.insert(challenge + type);
      ++playbacks;
      try {
        const auto& ref = refs.at(token);
        const nuplan::LogReader log(ref.db_path);
        const scene::Scenario sc = nuplan::load_scenario(log, ref);
        auto& map = maps[sc.map_location];
        if (!map) map = std::make_unique<scene::Map>(nuplan::read_map(dataset->maps_root, sc.map_location));
        features::FeatureBuilder builder{ops::ComputeDevice{}};
        const auto& ego = j["ego"];
        std::vector<std::string> frames;
        for (size_t k = 0; k < ego.size(); k += static_cast<size_t>(o.frame_step)) {
          scene::Frame fr = sc.at(static_cast<int>(k));
          fr.ego.rear_axle = {ego[k][0].get<double>(), ego[k][1].get<double>(), ego[k][2].get<double>()};
          fr.ego.vx = ego[k][3].get<double>(), fr.ego.vy = 0.0;
          features::FeatureInput in = features::feature_input(sc, static_cast<int>(k));
          in.current = &fr;
          Tensor raster;
          builder.build(*map, in, raster);
          RgbImage img = raster_picture(raster);
          const auto& g = kernels::kRasterGrid;
          auto dot = [&](scene::Point w, std::array<std::uint8_t, 3> rgb, int r) {
            const scene::Point uv = g.to_pixel(scene::to_local(fr.ego.rear_axle, w));
            for (int y = static_cast<int>(uv.y * 2) - r; y <= static_cast<int>(uv.y * 2) + r; ++y)
              for (int x = static_cast<int>(uv.x * 2) - r; x <= static_cast<int>(uv.x * 2) + r; ++x)
                if (x >= 0 && y >= 0 && x < 2 * g.cols && y < 2 * g.rows) std::copy(rgb.begin(), rgb.end(), img.at(x, y));
          };
          for (size_t q = k + 5; q < sc.frames.size() && q < k + 80; q += 5) dot(sc.frames[q].ego.rear_axle.point(), {255, 40, 220}, 1);
          if (j["plans"].contains(std::to_string(k)))
            for (const auto& pt : j["plans"][std::to_string(k)]) dot({pt[0].get<double>(), pt[1].get<double>()}, {60, 255, 60}, 2);
          for (const scene::Point& c : scene::footprint(fr.ego.rear_axle)) dot(c, {255, 255, 255}, 1);
          const std::string name = challenge + "_" + planner + "_" + token + "_" + std::to_string(k) + ".png";
          write_png((out / name).string(), img);
          frames.push_back(name);
        }
        p << "<h2>BEV playback</h2><p>Map and logged objects around the simulated ego (white corners); its plan green, the expert's path "
             "magenta; composite then the six raster channels. Iteration <span id='it'>0</span>.</p>"
          << "<input type='range' min='0' max='" << frames.size() - 1 << "' value='0' style='width:600px' oninput=\"document.getElementById('f').src=F[this.value];"
          << "document.getElementById('it').textContent=this.value*" << o.frame_step << "\"><br><img id='f' src='" << frames.front() << "'><script>var F=[";
        for (size_t q = 0; q < frames.size(); ++q) p << (q ? "," : "") << "'" << frames[q] << "'";
        p << "];</script>";
      } catch (const std::exception& e) {
        p << "<p class='fail'>no playback: " << esc(e.what()) << "</p>";
      }
    }
    p << "</body></html>";
    io::write_file_atomic(out / page, p.str());
  }
  index << "</table>";
  if (!run_stages.empty())
    index << "<h2>Planner step, by stage (every step of every run)</h2>" << stage_table(run_stages) << "<p>" << run_fallbacks
          << " steps fell back (see each scenario's page for why).</p>";
  index << "</body></html>";
  io::write_file_atomic(out / "index.html", index.str());
  return (out / "index.html").string();
}

}  // namespace hoplan::report
