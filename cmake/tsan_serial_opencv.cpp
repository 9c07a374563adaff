// Linked into every executable of the tsan preset (cmake/OmniluxTargets.cmake).
// OpenCV's parallel_for_ hands its stripes to TBB and joins through TBB's own
// primitives, which ThreadSanitizer does not see: each loop body would be reported as
// racing with the thread that reads its output. Run OpenCV's loops on the calling
// thread, so that every report is about omnilux's own threads.
#include <opencv2/core/utility.hpp>

namespace {
const bool kOpenCvSerial = [] {
  cv::setNumThreads(1);
  return true;
}();
}  // namespace
