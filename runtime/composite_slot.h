// The newest composite, shared by the outputs: the compositor thread publishes every
// frame, readers (HTTP handlers, the window, the files writer) take the latest or wait
// for a newer one. Publishing never waits for a reader.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <vector>

#include <opencv2/core.hpp>

namespace omnilux {

struct Composite {
  cv::Mat image;                   // BGR, 8 bits per channel
  cv::Mat raw;                     // the live frame it was made from (BGR8; may share `image`'s pixels)
  std::uint64_t index = 0;         // composites since start, from 1
  std::uint64_t frame_sequence = 0;  // the camera's sequence number of the live frame
  std::int64_t frame_ns = 0;       // when the live frame was taken (steady clock)
  std::int64_t done_ns = 0;        // when the composite was ready (steady clock)
  bool with_layers = false;        // false: the live frame shown as is (no map yet)
  std::uint64_t map_generation = 0;  // which published map state was applied; 0 none
  // 8-bit code -> linear value of the viewport (256 entries), for linear outputs; null: sRGB.
  std::shared_ptr<const std::vector<float>> linear_lut;
};

class CompositeSlot {
 public:
  void publish(std::shared_ptr<const Composite> composite);
  // The newest composite; null before the first.
  std::shared_ptr<const Composite> latest() const;
  // The newest composite once its index exceeds `after_index`; null on timeout or close.
  std::shared_ptr<const Composite> wait_newer(std::uint64_t after_index, std::chrono::milliseconds timeout) const;
  // Wakes every waiter for good (shutdown).
  void close();

 private:
  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;
  std::shared_ptr<const Composite> latest_;
  bool closed_ = false;
};

}  // namespace omnilux
