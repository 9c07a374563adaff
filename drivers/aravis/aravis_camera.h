// The Aravis backend: GigE Vision and USB3 Vision (GenICam) machine-vision cameras.
//
// Brackets are exact where the camera has a software trigger (TriggerSelector =
// FrameStart, TriggerSource = Software): the exposure is written and read back while no
// frame is in flight, then one frame is triggered and tagged with it, so a bracket of N
// takes N frame periods. Without a software trigger the camera free-runs and frames are
// tagged from the read-back value once `exposure_latency_frames` have passed; with
// ChunkExposureTime chunk data, from the chunk. Buffers whose status is not success
// (missing packets, timeouts) are dropped and counted; a run of them is an error. When
// the control channel is lost the backend reconnects with exponential backoff and
// re-applies the configuration; the frame stream reports the gap as an invalid frame, so
// a bracket in flight fails instead of mixing frames from before and after.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <vector>

#include "core/problem.h"
#include "core/result.h"
#include "drivers/camera.h"
#include "drivers/camera_options.h"
#include "drivers/device_info.h"

namespace omnilux {

struct AravisOptions {
  int buffer_count = 8;                 // buffers in the stream's pool
  bool use_software_trigger = true;     // when the camera has one
  int exposure_latency_frames = 2;      // free-running cameras without exposure chunks
  int max_consecutive_lost = 8;         // dropped buffers in a row before it is an error
  // A triggered frame that has not arrived after this long is counted lost and triggered
  // again.
  std::chrono::milliseconds trigger_timeout{1000};
  int reconnect_attempts = 5;
  std::chrono::milliseconds reconnect_backoff{100};  // doubles after each attempt

  bool operator==(const AravisOptions&) const = default;
  Problems validate() const;
};

// Counters of the transport, since the camera was created.
struct AravisTransportStats {
  std::uint64_t lost_buffers = 0;   // status not success (missing packets, timeout, ...)
  std::uint64_t triggers = 0;
  std::uint64_t reconnects = 0;
};

// Every device Aravis discovers: vendor, model, serial, driver the protocol, bus the
// address; formats by GenICam name. GigE Vision discovery broadcasts on every network
// interface.
std::vector<DeviceInfo> list_aravis_devices();
// One device by id or address, without discovery.
Result<DeviceInfo> query_aravis_device(const std::string& id);

// An unopened Aravis camera; `options.device` is an Aravis device id or an IP address
// (opened without discovery); empty: the first device found. "Fake_1" is Aravis's
// in-process simulated camera.
std::unique_ptr<Camera> make_aravis_camera(const CameraOptions& options, const AravisOptions& aravis = {});

// The transport counters of a camera made by make_aravis_camera (zeros for any other).
AravisTransportStats aravis_transport_stats(const Camera& camera);

}  // namespace omnilux
