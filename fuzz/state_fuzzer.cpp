// The daemon's saved state, loaded as at start-up (load_newest over the generations, each
// through the map pipeline's load). The first byte picks which file of the generation the
// rest of the input replaces (state.json, summary.json, calibration.json, layers.json);
// the generation's other files are a small valid state.
#include <array>
#include <map>

#include "app/map_pipeline.h"
#include "app/sato_pipeline.h"
#include "config/loader.h"
#include "fuzz_input.h"
#include "map_fixture.h"
#include "pipeline/calibration/tsai_camera.h"
#include "pipeline/map/radiance_map_io.h"
#include "render/layers.h"
#include "runtime/state_store.h"

namespace {

namespace fs = std::filesystem;
using namespace omnilux;

constexpr std::array<const char*, 4> kFuzzedFiles = {"state.json", "summary.json", "calibration.json", "layers.json"};
constexpr int kViewportWidth = 16;  // small, so that a load is quick
constexpr int kViewportHeight = 12;

// A rig without objects: a loaded state's layers are then never re-rendered for others.
constexpr const char* kRig = R"(
[[cameras]]
name = "viewport"
role = "viewport"
driver = "sim"
pixel_format = "rgb8"
width = 16
height = 12

[[cameras]]
name = "fisheye"
role = "fisheye"
driver = "sim"
pixel_format = "rgb8"
width = 8
height = 8

[[cameras.positions]]
tag = "C1"
position_m = [-0.25, 0.30, 0.05]

[[cameras.positions]]
tag = "C2"
position_m = [0.25, 0.30, 0.05]
)";

constexpr const char* kSummary = R"({"objects": [], "layers": {"live_exposure_us": 1000}})";

struct Fixture {
  fs::path state_dir;
  fs::path generation;
  std::map<std::string, std::string> originals;  // the valid files, by name
  std::unique_ptr<MapPipeline> pipeline;
};

std::string read_text(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

Fixture& fixture() {
  static Fixture f = [] {
    Fixture x;
    const ConfigLoad config = parse_config(kRig, "rig.toml");
    if (!config.ok()) fuzz::setup_failed(config.report());
    Result<std::unique_ptr<MapPipeline>> pipeline = make_sato_pipeline(*config.config, "rig.toml");
    if (!pipeline.ok()) fuzz::setup_failed(pipeline.error().message);
    x.pipeline = std::move(*pipeline);

    x.state_dir = fuzz::scratch_dir() / "state";
    StateStore store(x.state_dir);
    Result<StateGeneration> g = store.save([](const fs::path& dir) -> Status {
      TsaiCamera camera;
      camera.intrinsics.width = kViewportWidth;
      camera.intrinsics.height = kViewportHeight;
      camera.intrinsics.cx = kViewportWidth / 2.0;
      camera.intrinsics.cy = kViewportHeight / 2.0;
      camera.intrinsics.f = 10;
      camera.T = Eigen::Vector3d(0, 0, 1);
      if (Status s = save_tsai_camera((dir / "calibration.json").string(), camera); !s.ok()) return s;
      if (Status s = save_radiance_map(dir / "radiance_map", fuzz::small_radiance_map()); !s.ok()) return s;
      if (Status s = save_layers(dir / "layers.exr", Layers::empty({kViewportWidth, kViewportHeight})); !s.ok()) {
        return s;
      }
      fuzz::write_file(dir / "summary.json", std::string_view(kSummary));
      return {};
    });
    if (!g.ok()) fuzz::setup_failed(g.error().message);
    x.generation = g->dir;
    for (const char* name : kFuzzedFiles) x.originals[name] = read_text(x.generation / name);
    // The valid state loads: otherwise every input would fail the same way.
    Result<std::shared_ptr<const MapState>> loaded = x.pipeline->load(x.generation);
    if (!loaded.ok()) fuzz::setup_failed(loaded.error().message);
    return x;
  }();
  return f;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size < 1 || size > fuzz::kMaxTextBytes) return 0;
  Fixture& f = fixture();
  for (const auto& [name, text] : f.originals) fuzz::write_file(f.generation / name, text);
  fuzz::write_file(f.generation / kFuzzedFiles[data[0] % kFuzzedFiles.size()], data + 1, size - 1);
  StateStore store(f.state_dir);
  fuzz::check_failure(load_newest<std::shared_ptr<const MapState>>(
      store, [&](const StateGeneration& g) { return f.pipeline->load(g.dir); }), data, size);
  return 0;
}
