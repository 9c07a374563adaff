// omnilux probe: the radiance map seen from a point, as an equirectangular HDR
// environment map (and its nine SH irradiance coefficients).
#include <cstdio>

#include <CLI/CLI.hpp>

#include "cli/cli_checks.h"
#include "cli/command.h"
#include "core/error.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/environment_map.h"
#include "render/map_radiance_field.h"
#include "render/probe.h"

namespace omnilux {
namespace {

class ProbeCommand : public Command {
 public:
  void configure(CLI::App& app) override {
    app.add_option("--map", map_dir_, "radiance_map/ folder (omnilux map --out)")->required();
    app.add_option("--at", at_, "Point to look from, world (board) frame, metres: X,Y,Z")
        ->required()
        ->delimiter(',')
        ->expected(3)
        ->check(within(check::kCoordinateM));
    app.add_option("--out", out_, "Equirectangular EXR to write (z up, pbrt's lat-long convention)")->required();
    app.add_option("--sh9", sh9_file_, "Also write the nine SH irradiance coefficients as JSON");
    app.add_option("--width", options_.width, "Width of the map in pixels (height: half of it)")
        ->check(within(2, 16384, "px"));
    app.add_option("--samples", options_.samples_per_axis, "n x n rays per pixel")->check(within(1, 16));
    app.footer(
        "The EXR holds linear RGB radiance in the map's units and a 'distance_m' plane (metres to the surface "
        "each pixel sees; +inf for the distant environment).");
  }

  int run() override {
    if (options_.width % 2 != 0) {
      std::fprintf(stderr, "omnilux probe: --width must be even\n");
      return 2;
    }
    Result<RadianceMap> map = load_radiance_map(map_dir_);
    if (!map.ok()) {
      std::fprintf(stderr, "omnilux probe: %s\n", map.error().message.c_str());
      return exit_status(map.error().code);
    }
    const MapRadianceField field(*map);
    const Eigen::Vector3d at(at_[0], at_[1], at_[2]);
    const ExrImage probe = render_probe(field, at, options_);
    if (const Status written = write_exr(out_, probe); !written.ok()) {
      std::fprintf(stderr, "omnilux probe: %s\n", written.error().message.c_str());
      return exit_status(written.error().code);
    }
    const Sh9 sh = EnvironmentMap(probe.bgr).sh9();
    std::printf("probe at (%.3f, %.3f, %.3f): %dx%d -> %s; L00 = (%.4g, %.4g, %.4g)\n", at.x(), at.y(), at.z(),
                probe.bgr.cols, probe.bgr.rows, out_.c_str(), sh.coefficients[0].x(), sh.coefficients[0].y(),
                sh.coefficients[0].z());
    if (!sh9_file_.empty()) {
      if (const Status written = write_sh9_json(sh9_file_, sh, at); !written.ok()) {
        std::fprintf(stderr, "omnilux probe: %s\n", written.error().message.c_str());
        return exit_status(written.error().code);
      }
    }
    return 0;
  }

 private:
  std::string map_dir_;
  std::vector<double> at_;
  std::string out_;
  std::string sh9_file_;
  ProbeOptions options_;
};

}  // namespace

std::unique_ptr<Command> make_probe_command() { return std::make_unique<ProbeCommand>(); }

}  // namespace omnilux
