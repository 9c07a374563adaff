// The exposures.txt of a plain bracket folder (`omnilux hdr --bracket DIR`), beside two
// small valid images; a folder that reads goes on to sorted_bracket as the merge does.
#include <opencv2/imgcodecs.hpp>

#include "core/error.h"
#include "fuzz_input.h"
#include "pipeline/hdr/hdr_bracket.h"

namespace {

const std::filesystem::path& fixture() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path d = omnilux::fuzz::scratch_dir() / "bracket";
    std::filesystem::create_directories(d);
    constexpr int kSide = 4;  // as small as an image gets while still being one
    for (const char* name : {"a.png", "b.png"}) {
      if (!cv::imwrite((d / name).string(), cv::Mat(kSide, kSide, CV_8UC3, cv::Scalar(40, 80, 120)))) {
        omnilux::fuzz::setup_failed("cannot write " + (d / name).string());
      }
    }
    return d;
  }();
  return dir;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  using namespace omnilux;
  if (size > fuzz::kMaxTextBytes) return 0;
  const std::filesystem::path& dir = fixture();
  fuzz::write_file(dir / "exposures.txt", data, size);
  Result<std::vector<BracketFrame>> frames = read_bracket_folder(dir);
  fuzz::check_failure(frames, data, size);
  if (!frames.ok()) return 0;
  try {
    (void)sorted_bracket(*frames);
  } catch (const Error&) {
    // Its documented refusal of a bad bracket.
  }
  return 0;
}
