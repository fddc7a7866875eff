// seamtrack render: synthetic stripe images with exact ground truth.
//
//   seamtrack render --scenario FILE --sensor FILE --out DIR [--name STEM] [--frames N]
//   seamtrack render --joint butt --y-mm 0.5 --alpha-deg 5 --preset noisy --out DIR ...
//
// Writes DIR/STEM.png and DIR/STEM.json (frames > 1: STEM_000.png, ...).
// Without --scenario the common-case flags describe the scenario; with it,
// only --preset, --seed, --bit-depth, --dropout-at-seam and --frames apply
// and a scene flag (--joint, --y-mm, ...) is refused naming both. Files that
// exist are refused unless --force; the frames are rendered into a hidden
// folder beside DIR and moved into DIR only when all are written.
// Scenario keys: sim/README.md.
#include <cstdio>
#include <filesystem>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "command.hpp"
#include "output.hpp"
#include "progress.hpp"
#include "seamtrack/core/config.hpp"
#include "seamtrack/core/sensor_model.hpp"
#include "seamtrack/sim/render.hpp"

namespace seamtrack::cli {
namespace {

constexpr const char* kDefaultSensorFile = "testdata/sensor.yaml";

struct RenderArgs {
  std::string scenario_file;
  std::string sensor_file = kDefaultSensorFile;
  std::string out_dir;
  std::string name;
  int frames = 1;
  // Common cases without a scenario file.
  std::string joint;
  double y_mm = 0.0, z_mm = 0.0, alpha_deg = 0.0, yaw_deg = 0.0;
  std::optional<double> gap_mm, mismatch_mm, step_mm, opening_deg, depth_mm, thickness_mm;
  std::optional<double> sigma_px, peak_fs;
  std::string preset;
  std::optional<std::uint64_t> seed;
  std::optional<int> bit_depth;
  bool dropout_at_seam = false;
  bool shiny_walls = false;
  bool quiet = false;
  bool force = false;
  std::string scene_flag;  // the first scene flag given (refused with --scenario)
};

// The artefact presets the test sets use (testdata/README.md).
void apply_preset(sim::Scenario& sc, const std::string& preset) {
  if (preset.empty()) return;
  const auto p = sim::artefact_preset_from_string(preset);
  if (!p) {
    throw ConfigError("--preset", "preset", "unknown preset '" + preset + "' (clean, noisy, hard)");
  }
  sim::apply_preset(sc.options.artefacts, *p);
}

void set_seeds(sim::Scenario& sc, std::uint64_t seed) {
  sim::Artefacts& a = sc.options.artefacts;
  a.read_noise.seed = seed * 16 + 1;
  a.shot_noise.seed = seed * 16 + 2;
  a.speckle.seed = seed * 16 + 3;
  a.background.seed = seed * 16 + 4;
  a.ghost.seed = seed * 16 + 5;
  a.spatter.seed = seed * 16 + 6;
  a.dropouts.seed = seed * 16 + 7;
}

std::string scenario_yaml_from_flags(const RenderArgs& r) {
  std::ostringstream y;
  y.precision(17);
  y << "name: " << (r.name.empty() ? "render" : r.name) << "\n";
  y << "workpiece:\n  joint: " << r.joint << "\n";
  if (r.gap_mm) y << "  gap_mm: " << *r.gap_mm << "\n";
  if (r.mismatch_mm) y << "  mismatch_mm: " << *r.mismatch_mm << "\n";
  if (r.step_mm) y << "  step_mm: " << *r.step_mm << "\n";
  if (r.opening_deg) y << "  opening_angle_deg: " << *r.opening_deg << "\n";
  if (r.depth_mm) y << "  depth_mm: " << *r.depth_mm << "\n";
  if (r.thickness_mm) y << "  plate_thickness_mm: " << *r.thickness_mm << "\n";
  y << "placement: {p_S_mm: [0, " << r.y_mm << ", " << r.z_mm << "], alpha_deg: " << r.alpha_deg
    << ", yaw_deg: " << r.yaw_deg << "}\n";
  if (r.sigma_px || r.peak_fs) {
    y << "stripe:\n";
    if (r.sigma_px) y << "  sigma_px: " << *r.sigma_px << "\n";
    if (r.peak_fs) y << "  peak_fs: " << *r.peak_fs << "\n";
  }
  return y.str();
}

int run_render(const RenderArgs& r) {
  if (!r.scenario_file.empty() && !r.scene_flag.empty()) {
    std::fprintf(stderr,
                 "seamtrack render: %s conflicts with --scenario: the scenario file describes the "
                 "scene (drop one of the two)\n",
                 r.scene_flag.c_str());
    return 2;
  }
  if (r.bit_depth && *r.bit_depth != 8 && *r.bit_depth != 10 && *r.bit_depth != 12) {
    std::fprintf(stderr, "seamtrack render: --bit-depth must be 8, 10 or 12, got %d\n",
                 *r.bit_depth);
    return 2;
  }
  {
    std::error_code ec;
    if (std::filesystem::exists(r.out_dir, ec) && !std::filesystem::is_directory(r.out_dir, ec)) {
      std::fprintf(stderr, "seamtrack render: --out: '%s' exists and is not a folder\n",
                   r.out_dir.c_str());
      return 2;
    }
  }
  if (r.sensor_file == kDefaultSensorFile && !std::filesystem::exists(r.sensor_file)) {
    // The default is relative to the working directory (the repository's root).
    std::fprintf(stderr,
                 "render: no --sensor given, and the default %s is not in the working directory "
                 "(run from the repository's root, or pass --sensor FILE)\n",
                 kDefaultSensorFile);
    return 2;
  }
  const SensorModel sensor = load_sensor_model(r.sensor_file);
  sim::Scenario sc;
  if (!r.scenario_file.empty()) {
    require_input_file(r.scenario_file);
    sc = sim::load_scenario(r.scenario_file);
  } else {
    if (r.joint.empty()) {
      std::fprintf(
          stderr,
          "seamtrack render: give --scenario FILE or --joint TYPE (butt, lap, fillet, v_groove)\n");
      return 2;
    }
    sc = sim::parse_scenario(ConfigNode::parse(scenario_yaml_from_flags(r), "command line"));
  }
  apply_preset(sc, r.preset);
  if (r.seed) set_seeds(sc, *r.seed);
  if (r.dropout_at_seam) {
    sc.options.artefacts.dropouts.enabled = true;
    sc.options.artefacts.dropouts.at_seam = true;
  }
  if (r.shiny_walls) {
    sim::SurfaceOptics wall = sc.workpiece.wall_optics.value_or(sc.workpiece.optics);
    wall.shiny = true;
    sc.workpiece.wall_optics = wall;
  }
  if (r.bit_depth) sc.options.bit_depth = *r.bit_depth;
  const std::string stem = !r.name.empty() ? r.name : (sc.name.empty() ? "render" : sc.name);
  if (stem.find('/') != std::string::npos || stem == "." || stem == "..") {
    std::fprintf(stderr, "seamtrack render: --name: '%s' is not a file stem\n", stem.c_str());
    return 2;
  }
  auto suffix_of = [&](int k) {
    char suffix[32] = "";
    if (r.frames > 1) std::snprintf(suffix, sizeof suffix, "_%03d", k);
    return std::string(suffix);
  };
  const std::filesystem::path out_dir(r.out_dir);
  if (!r.force) {
    for (int k = 0; k < r.frames; ++k) {
      for (const char* ext : {".png", ".json"}) {
        const auto f = out_dir / (stem + suffix_of(k) + ext);
        std::error_code ec;
        if (std::filesystem::exists(f, ec)) {
          std::fprintf(stderr,
                       "seamtrack render: --out: %s already exists (give --force to replace it, "
                       "or another --name or --out)\n",
                       f.c_str());
          return 2;
        }
      }
    }
  }
  std::string why;
  const std::filesystem::path abs_out = std::filesystem::absolute(out_dir);
  auto staged = StagedDir::prepare(
      abs_out.parent_path() / (abs_out.filename().string() + ".render"), false, "--out", &why);
  if (!staged) {
    std::fprintf(stderr, "seamtrack render: %s\n", why.c_str());
    return 2;
  }
  sim::Renderer renderer(sensor, sc);
  Progress progress(r.quiet);
  progress.phase("render, frames", static_cast<std::uint64_t>(r.frames));
  for (int k = 0; k < r.frames; ++k) {
    renderer.set_frame_index(sc.options.frame_index + static_cast<std::uint64_t>(k));
    sim::RenderResult res;
    renderer.render_into(res.image, &res.truth);
    const std::string suffix = suffix_of(k);
    sim::save_rendered(res, staged->work(), stem + suffix);
    progress.step();
    if (!r.quiet) {
      const auto& s = res.truth.seam;
      std::printf(
          "%s/%s%s.png joint=%s seam column=%.3f row=%.3f p_S=(%.4f, %.4f, %.4f) mm alpha=%.4f "
          "deg%s%s\n",
          r.out_dir.c_str(), stem.c_str(), suffix.c_str(),
          std::string(to_string(res.truth.joint)).c_str(), s.column, s.row, s.p_S_mm.x(),
          s.p_S_mm.y(), s.p_S_mm.z(), s.alpha_rad * 180.0 / 3.14159265358979323846,
          res.truth.expect_flag ? " expect-flag: " : "", res.truth.expect_reason.c_str());
    }
  }
  progress.finish();
  // All frames written: move them into DIR (made now if it is new).
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    std::fprintf(stderr, "seamtrack render: --out: cannot create %s: %s\n", out_dir.c_str(),
                 ec.message().c_str());
    return 1;
  }
  for (const auto& e : std::filesystem::directory_iterator(staged->work())) {
    std::filesystem::rename(e.path(), out_dir / e.path().filename(), ec);
    if (ec) {
      std::fprintf(stderr, "seamtrack render: cannot move %s into %s: %s\n",
                   e.path().filename().c_str(), out_dir.c_str(), ec.message().c_str());
      return 1;
    }
  }
  return 0;
}

void setup_render(CLI::App& app) {
  auto* cmd = app.add_subcommand(
      "render", "Render synthetic stripe images with exact ground truth (PNG + JSON)");
  static RenderArgs args;
  cmd->add_option("--scenario", args.scenario_file, "scenario YAML (keys: sim/README.md)");
  cmd->add_option("--sensor", args.sensor_file, "sensor model (default testdata/sensor.yaml)");
  cmd->add_option("--out", args.out_dir, "output directory")->required();
  cmd->add_option("--name", args.name, "file stem (default: the scenario name)");
  cmd->add_option("--frames", args.frames, "render N frames (frame index k: fresh noise), STEM_NNN")
      ->check(CLI::Range(1, 100000));
  static std::vector<CLI::Option*> scene_opts;
  scene_opts.push_back(
      cmd->add_option("--joint", args.joint, "without --scenario: butt, lap, fillet or v_groove"));
  scene_opts.push_back(cmd->add_option("--y-mm", args.y_mm, "seam point y_S (mm)"));
  ;
  scene_opts.push_back(cmd->add_option("--z-mm", args.z_mm, "seam point z_S (mm)"));
  ;
  scene_opts.push_back(cmd->add_option("--alpha-deg", args.alpha_deg, "seam angle alpha (deg)"));
  ;
  scene_opts.push_back(cmd->add_option("--yaw-deg", args.yaw_deg,
                                       "seam direction turned about the seam normal (deg)"));
  ;
  scene_opts.push_back(
      cmd->add_option("--gap-mm", args.gap_mm, "butt gap / v_groove root gap (mm)"));
  ;
  scene_opts.push_back(cmd->add_option("--mismatch-mm", args.mismatch_mm, "butt mismatch (mm)"));
  ;
  scene_opts.push_back(cmd->add_option("--step-mm", args.step_mm, "lap step (mm)"));
  ;
  scene_opts.push_back(
      cmd->add_option("--opening-deg", args.opening_deg, "fillet / v_groove opening angle (deg)"));
  ;
  scene_opts.push_back(cmd->add_option("--depth-mm", args.depth_mm, "v_groove depth (mm)"));
  ;
  scene_opts.push_back(
      cmd->add_option("--thickness-mm", args.thickness_mm, "plate thickness (mm)"));
  ;
  scene_opts.push_back(
      cmd->add_option("--sigma-px", args.sigma_px, "stripe sigma along the column (px)"));
  ;
  scene_opts.push_back(
      cmd->add_option("--peak-fs", args.peak_fs, "stripe peak (fraction of full scale)"));
  ;
  cmd->add_option("--preset", args.preset, "artefacts: clean, noisy or hard");
  cmd->add_option("--seed", args.seed, "seed for every artefact");
  cmd->add_option("--bit-depth", args.bit_depth, "8, 10 or 12");
  cmd->add_flag("--dropout-at-seam", args.dropout_at_seam, "hide the stripe at the seam");
  cmd->add_flag("--shiny-walls", args.shiny_walls,
                "the joint's walls (gap walls, V faces) as bright as the plate whatever their "
                "incidence");
  cmd->add_flag("--quiet", args.quiet, "print nothing on success (and no progress line)");
  cmd->add_flag("--force", args.force, "replace output files that exist");
  cmd->callback([] {
    for (const CLI::Option* o : scene_opts) {
      if (o->count() > 0 && args.scene_flag.empty()) args.scene_flag = o->get_name();
    }
    try {
      set_exit_code(run_render(args));
    } catch (const ConfigError& e) {
      std::fprintf(stderr, "seamtrack render: %s\n", e.what());
      set_exit_code(2);
    } catch (const std::exception& e) {
      std::fprintf(stderr, "seamtrack render: %s\n", e.what());
      set_exit_code(1);
    }
  });
}

}  // namespace
}  // namespace seamtrack::cli

SEAMTRACK_COMMAND(seamtrack::cli::setup_render)
