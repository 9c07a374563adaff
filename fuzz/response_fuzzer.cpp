// A camera response curve file (hdr.response_file, `omnilux hdr --response`); a curve
// that loads must survive its JSON form and give finite exposures.
#include <cmath>
#include <cstdlib>

#include "fuzz_input.h"
#include "pipeline/hdr/response_curve.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  Result<ResponseCurve> curve = load_response(fuzz::write_scratch("response.json", data, size));
  fuzz::check_failure(curve, data, size);
  if (!curve.ok()) return 0;
  Result<ResponseCurve> again = response_from_json(response_to_json(*curve), "response.json");
  if (!again.ok()) {
    std::fprintf(stderr, "response_to_json does not read back: %s\n", again.error().message.c_str());
    std::abort();
  }
  const SensorLevels& levels = curve->levels();
  for (int c = 0; c < curve->channels(); ++c) {
    for (double z : {levels.black_level, levels.mid(), levels.saturation_level}) {
      if (!std::isfinite(curve->exposure(c, z))) {
        std::fprintf(stderr, "exposure(%d, %g) is not finite\n", c, z);
        std::abort();
      }
    }
  }
  return 0;
}
