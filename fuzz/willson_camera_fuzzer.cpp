// A calibrated camera file of Willson's Tsai release.
#include "fuzz_input.h"
#include "pipeline/calibration/willson_files.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  if (size > omnilux::fuzz::kMaxTextBytes) return 0;
  omnilux::fuzz::check_failure(
      omnilux::load_willson_camera(omnilux::fuzz::write_scratch("camera.cp", data, size).string()), data, size);
  return 0;
}
