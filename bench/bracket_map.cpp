#include "bench/bracket_map.h"

#include "pipeline/hdr_merge.h"
#include "pipeline/map_builder.h"
#include "pipeline/response_recovery.h"

namespace omnilux::bench {

RadianceMap map_from_brackets(const std::vector<BracketFrame>& c1, const FisheyeCamera& camera1,
                              const std::vector<BracketFrame>& c2, const FisheyeCamera& camera2,
                              const MapOptions& options) {
  HdrOptions hdr;
  hdr.response = ResponseMode::kRecover;
  const ResponseCurve curve = recover_response(c1, hdr);
  const FisheyeCapture fev1{merge_bracket(c1, curve, hdr).radiance, camera1};
  const FisheyeCapture fev2{merge_bracket(c2, curve, hdr).radiance, camera2};
  return build_radiance_map(fev1, fev2, options, LensFalloff::sato1999());
}

}  // namespace omnilux::bench
