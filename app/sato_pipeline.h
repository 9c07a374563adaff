// The method of Sato, Sato & Ikeuchi behind the daemon's MapPipeline interface: Tsai
// calibration of the viewport, HDR merge of the fisheye brackets, omni-directional
// stereo, the radiance map, and the layers the compositor applies to live frames.
#pragma once

#include "app/map_pipeline.h"

namespace omnilux {

// The PipelineFactory of `omnilux run`.
Result<std::unique_ptr<MapPipeline>> make_sato_pipeline(const RigConfig& config,
                                                        const std::filesystem::path& config_file);

}  // namespace omnilux
