// An OpenEXR image (a map's fev1.exr, saved layers, files outputs).
#include "core/exr_io.h"
#include "fuzz_input.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxBinaryBytes) return 0;
  fuzz::check_failure(read_exr(fuzz::write_scratch("image.exr", data, size)), data, size);
  return 0;
}
