#include "daemon/runtime/sato_pipeline.h"

namespace omnilux {

namespace {

// Until the HDR, stereo, mesh and layer stages exist, every build says so: the daemon
// runs its live path (frames shown as they are) and reports the failed build.
class SatoPipeline final : public MapPipeline {
 public:
  Result<std::shared_ptr<const MapState>> build(const BuildInput&, const MapState*, const ProgressFn&,
                                                const std::stop_token&) override {
    return fail(ErrorCode::kUnsupported, "the radiance-map pipeline is not in this build of omnilux yet");
  }
  Result<std::shared_ptr<const MapState>> rerender(const MapState&, const ProgressFn&, const std::stop_token&) override {
    return fail(ErrorCode::kUnsupported, "the layer renderer is not in this build of omnilux yet");
  }
  Result<std::shared_ptr<const MapState>> load(const std::filesystem::path& dir) override {
    return fail(ErrorCode::kUnsupported, dir.string() + ": this build of omnilux cannot read saved maps yet");
  }
};

}  // namespace

Result<std::unique_ptr<MapPipeline>> make_sato_pipeline(const RigConfig&, const std::filesystem::path&) {
  return std::unique_ptr<MapPipeline>(new SatoPipeline());
}

}  // namespace omnilux
