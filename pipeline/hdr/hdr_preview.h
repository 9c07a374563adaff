// A tone-mapped 8-bit preview of an HDR image, for people (not for measurement).
#pragma once

#include <opencv2/core/mat.hpp>

namespace omnilux {

// CV_8UC3 (B, G, R) from CV_32FC3 radiance: OpenCV's Reinhard operator with gamma 2.2.
// Any finite non-negative input gives a defined image; an all-zero one gives black.
cv::Mat tonemap_preview(const cv::Mat& radiance);

}  // namespace omnilux
