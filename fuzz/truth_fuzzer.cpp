// A simulated recording's truth/truth.json, read for the fisheye lens as `omnilux map`
// and a replaying daemon read it; the recording around it is fixed and valid.
#include "app/rig_inputs.h"
#include "drivers/recording.h"
#include "fuzz_input.h"

namespace {

constexpr const char* kFisheye = "fisheye";

const omnilux::Recording& fixture() {
  using namespace omnilux;
  static const Recording recording = [] {
    RecordingManifest m;
    m.created_by = "omnilux fuzz";
    RecordedCamera camera;
    camera.name = kFisheye;
    camera.role = CameraRole::kFisheye;
    camera.pixel_format = PixelFormat::kMono8;
    camera.width = 8;
    camera.height = 8;
    m.cameras.push_back(camera);
    m.truth.push_back({"truth/truth.json", "the simulator's truth"});
    const std::filesystem::path dir = fuzz::scratch_dir() / "recording";
    fuzz::write_file(dir / kManifestFile, manifest_to_json(m).dump(1));
    fuzz::write_file(dir / "truth" / "truth.json", std::string_view("{}"));
    Result<Recording> r = Recording::open(dir);
    if (!r.ok()) fuzz::setup_failed(r.error().message);
    return *r;
  }();
  return recording;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const Recording& recording = fixture();
  fuzz::write_file(recording.path_of("truth/truth.json"), data, size);
  fuzz::check_failure(recorded_fisheye_intrinsics(recording, kFisheye), data, size);
  return 0;
}
