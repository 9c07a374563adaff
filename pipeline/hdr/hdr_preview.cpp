#include "pipeline/hdr/hdr_preview.h"

#include <opencv2/core.hpp>
#include <opencv2/photo.hpp>

#include "core/error.h"

namespace omnilux {

cv::Mat tonemap_preview(const cv::Mat& radiance) {
  if (radiance.type() != CV_32FC3) throw Error(ErrorCode::kInvalidArgument, "a preview needs CV_32FC3 radiance");
  cv::Mat out(radiance.size(), CV_8UC3, cv::Scalar::all(0));
  double max_value = 0;
  cv::minMaxLoc(radiance.reshape(1), nullptr, &max_value);
  if (!(max_value > 0)) return out;  // all black: the operator would divide by zero
  cv::Mat mapped;
  cv::createTonemapReinhard(2.2F)->process(radiance, mapped);
  // A guard: the operator divides by luminance, which is zero on black pixels.
  cv::patchNaNs(mapped, 0.0);
  mapped.convertTo(out, CV_8UC3, 255.0);
  return out;
}

}  // namespace omnilux
