#include "bench/bracket_map.h"

#include "pipeline/hdr/hdr_merge.h"
#include "pipeline/hdr/response_recovery.h"
#include "pipeline/map/map_builder.h"

namespace omnilux::bench {
namespace {

HdrOptions recovering() {
  HdrOptions hdr;
  hdr.response = ResponseMode::kRecover;
  return hdr;
}

}  // namespace

struct BracketMerger::Impl {
  HdrMerger merger;
};

BracketMerger::BracketMerger(const std::vector<BracketFrame>& bracket)
    : impl_(new Impl{HdrMerger(recover_response(bracket, recovering()), recovering())}) {}

BracketMerger::~BracketMerger() = default;

BracketMerger::Merged BracketMerger::merge(const std::vector<BracketFrame>& bracket) const {
  HdrImage image = impl_->merger.merge(bracket);
  return {std::move(image.radiance), std::move(image.mask)};
}

RadianceMap map_from_brackets(const std::vector<BracketFrame>& c1, const FisheyeCamera& camera1,
                              const std::vector<BracketFrame>& c2, const FisheyeCamera& camera2,
                              const MapOptions& options) {
  const BracketMerger merger(c1);
  const BracketMerger::Merged m1 = merger.merge(c1), m2 = merger.merge(c2);
  const FisheyeCapture fev1{m1.radiance, camera1, m1.flags};
  const FisheyeCapture fev2{m2.radiance, camera2, m2.flags};
  return build_radiance_map(fev1, fev2, options, LensFalloff::sato1999());
}

}  // namespace omnilux::bench
