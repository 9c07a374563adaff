#include "runtime/status.h"

#include <unistd.h>

#include "drivers/camera_options.h"
#include "runtime/prometheus.h"
#include "omnilux/build_config.h"

namespace omnilux {

namespace {

nlohmann::json optional_number(const std::optional<double>& v) { return v ? nlohmann::json(*v) : nlohmann::json(); }

nlohmann::json record_json(const RebuildRecord& r) {
  return {{"kind", r.kind},
          {"trigger", r.trigger},
          {"started_unix_ms", r.started_unix_ms},
          {"duration_s", r.duration_s},
          {"ok", r.ok},
          {"error", r.error},
          {"generation", r.generation},
          {"saved_generation", r.saved_generation},
          {"interim_generation", r.interim_generation},
          {"relight_ms", optional_number(r.relight_ms)},
          {"relight_estimated_rel_error", optional_number(r.relight_estimated_rel_error)},
          {"relight_latency_s", optional_number(r.relight_latency_s)},
          {"full_latency_s", optional_number(r.full_latency_s)},
          {"statistics", r.summary}};
}

double map_age_s(const StatusSnapshot& s) { return 1e-3 * static_cast<double>(s.unix_ms - s.map->built_unix_ms); }

}  // namespace

nlohmann::json status_json(const StatusSnapshot& s) {
  nlohmann::json out;
  out["service"] = "omnilux";
  out["version"] = OMNILUX_VERSION;
  out["pid"] = static_cast<int>(::getpid());
  out["uptime_s"] = s.uptime_s;
  out["config"] = {{"file", s.config_file},
                   {"loaded_unix_ms", s.config_loaded_unix_ms},
                   {"reloads_ok", s.reloads_ok},
                   {"reloads_failed", s.reloads_failed},
                   {"last_reload_error", s.last_reload_error}};
  out["state_dir"] = s.state_dir;

  nlohmann::json cameras = nlohmann::json::array();
  std::uint64_t camera_drops = 0;
  bool stale = false;
  for (const CameraWorkerStatus& c : s.cameras) {
    camera_drops += c.counters.dropped;
    stale = stale || c.stale;
    cameras.push_back({{"name", c.name},
                       {"role", std::string(camera_role_name(c.role))},
                       {"driver", std::string(driver_kind_name(c.driver))},
                       {"link", std::string(camera_link_name(c.link))},
                       {"stale", c.stale},
                       {"last_frame_age_s", c.last_frame_age_s < 0 ? nlohmann::json() : nlohmann::json(c.last_frame_age_s)},
                       {"frames", c.frames},
                       {"invalid", c.invalid + c.counters.invalid},
                       {"dropped", c.counters.dropped},
                       {"lost", c.counters.lost},
                       {"discarded", c.counters.discarded},
                       {"reconnects", c.reconnects},
                       {"position", c.position},
                       {"last_error", c.last_error}});
  }
  out["cameras"] = cameras;

  const LiveCompositorStatus& c = s.compositor;
  out["compositor"] = {{"composites", c.composites},
                       {"with_layers", c.with_layers},
                       {"failed", c.failed},
                       {"unusable", c.unusable},
                       {"recomposited", c.recomposited},
                       {"fps", c.latency.fps},
                       {"latency_ms", {{"p50", 1000 * c.latency.p50_s}, {"p99", 1000 * c.latency.p99_s}, {"max", 1000 * c.latency.max_s}}},
                       {"finished", c.finished}};
  std::uint64_t files_skipped = 0;
  nlohmann::json outputs = nlohmann::json::array();
  for (const FilesOutputStatus& f : s.files) {
    files_skipped += f.skipped;
    outputs.push_back({{"kind", "files"}, {"dir", f.dir}, {"written", f.written}, {"skipped", f.skipped}, {"failed", f.failed}, {"last_file", f.last_file}});
  }
  if (s.http) outputs.push_back({{"kind", "http"}, {"address", s.http->address}, {"images", s.http->images}});
  for (const OutputOptions& o : s.windows) {
    outputs.push_back({{"kind", "window"}, {"monitor", o.monitor}, {"fullscreen", o.fullscreen}});
  }
  out["outputs"] = outputs;
  out["drops"] = {{"compositor_queue", c.input_dropped}, {"cameras", camera_drops}, {"files", files_skipped}};

  if (s.map) {
    out["map"] = {{"generation", s.map->generation},
                  {"origin", s.map->origin},
                  {"trigger", s.map->trigger},
                  {"built_unix_ms", s.map->built_unix_ms},
                  {"age_s", map_age_s(s)},
                  {"relit", summary_relit(s.map->summary)},
                  {"estimated_rel_error", summary_relit_error(s.map->summary)},
                  {"summary", s.map->summary}};
  } else {
    out["map"] = nullptr;
  }

  const MapBuilderStatus& b = s.builder;
  out["rebuild"] = {{"running", b.running},
                    {"kind", b.kind},
                    {"trigger", b.trigger},
                    {"phase", b.phase},
                    {"progress", b.fraction},
                    {"elapsed_s", b.elapsed_s},
                    {"queued", b.queued},
                    {"builds_ok", b.builds_ok},
                    {"builds_failed", b.builds_failed},
                    {"relit", b.relit},
                    {"interim_generation", b.interim_generation},
                    {"last", b.last ? record_json(*b.last) : nlohmann::json()},
                    {"last_ok", b.last_ok ? record_json(*b.last_ok) : nlohmann::json()},
                    {"light", {{"baseline", optional_number(b.light_baseline)},
                               {"last", optional_number(b.light_last)},
                               {"threshold", s.light_change_threshold}}},
                    {"interval_s", s.rebuild_interval_s}};

  nlohmann::json errors = nlohmann::json::array();
  for (const ErrorEntry& e : s.recent_errors) {
    errors.push_back({{"unix_ms", e.unix_ms}, {"component", e.component}, {"message", e.message}});
  }
  out["errors"] = {{"total", s.errors_total}, {"recent", errors}};
  out["state"] = c.composites == 0 ? "starting" : (stale || !s.map) ? "degraded" : "live";
  return out;
}

std::string status_prometheus(const StatusSnapshot& s) {
  PrometheusWriter w;
  w.gauge("up", "1 while the daemon runs.", 1);
  w.gauge("uptime_seconds", "Seconds since the daemon started.", s.uptime_s);

  auto per_camera = [&](const std::string& name, const std::string& type, const std::string& help, auto value) {
    w.family(name, type, help);
    for (const CameraWorkerStatus& c : s.cameras) w.sample(static_cast<double>(value(c)), {{"camera", c.name}});
  };
  per_camera("camera_frames_total", "counter", "Frames the camera's thread handed on or captured.",
             [](const CameraWorkerStatus& c) { return c.frames; });
  per_camera("camera_dropped_frames_total", "counter", "Frames the driver's queue dropped (slow consumer).",
             [](const CameraWorkerStatus& c) { return c.counters.dropped; });
  per_camera("camera_lost_frames_total", "counter", "Gaps in the device's frame sequence.",
             [](const CameraWorkerStatus& c) { return c.counters.lost; });
  per_camera("camera_invalid_frames_total", "counter", "Frames rejected by the driver's checks.",
             [](const CameraWorkerStatus& c) { return c.invalid + c.counters.invalid; });
  per_camera("camera_reconnects_total", "counter", "Times the camera was opened again after a failure.",
             [](const CameraWorkerStatus& c) { return c.reconnects; });
  per_camera("camera_connected", "gauge", "1 when the camera is open and working.",
             [](const CameraWorkerStatus& c) { return c.link == CameraLink::kLive ? 1 : 0; });
  per_camera("camera_stale", "gauge", "1 when the viewport camera has sent no recent frame.",
             [](const CameraWorkerStatus& c) { return c.stale ? 1 : 0; });

  const LiveCompositorStatus& c = s.compositor;
  w.counter("composites_total", "Frames composited and shown.", static_cast<double>(c.composites));
  w.counter("composites_with_map_total", "Frames composited with the virtual objects.", static_cast<double>(c.with_layers));
  w.counter("compositor_dropped_frames_total", "Viewport frames dropped because the compositor lagged.",
            static_cast<double>(c.input_dropped));
  w.counter("compositor_failures_total", "Frames the map state failed to composite.", static_cast<double>(c.failed));
  w.gauge("composite_fps", "Composites per second over the recent window.", c.latency.fps);
  w.histogram("frame_latency_seconds", "Latency from frame capture to composite out.", kLatencyBucketsS,
              s.latency.cumulative, s.latency.count, s.latency.sum_s);
  w.gauge("frame_latency_p50_seconds", "Median latency over the recent window.", c.latency.p50_s);
  w.gauge("frame_latency_p99_seconds", "99th percentile latency over the recent window.", c.latency.p99_s);

  w.gauge("map_generation", "Generation of the map in use; 0 none.", s.map ? static_cast<double>(s.map->generation) : 0);
  w.gauge("map_age_seconds", "Age of the map in use; -1 none.", s.map ? map_age_s(s) : -1);
  const MapBuilderStatus& b = s.builder;
  w.family("map_builds_total", "counter", "Map builds and re-renders that ended, by result.");
  w.sample(static_cast<double>(b.builds_ok), {{"result", "ok"}});
  w.sample(static_cast<double>(b.builds_failed), {{"result", "failed"}});
  w.gauge("map_build_running", "1 while a map build runs.", b.running ? 1 : 0);
  w.gauge("map_build_progress", "Fraction of the running build done.", b.fraction);
  w.gauge("map_last_build_seconds", "Wall time of the last successful build; 0 none.",
          b.last_ok ? b.last_ok->duration_s : 0);
  w.gauge("map_relit", "1 while the map in use is an interim relit state.",
          s.map && summary_relit(s.map->summary) ? 1 : 0);
  w.gauge("map_relight_latency_seconds",
          "From the last successful build's capture to its first relit composite; -1 none.",
          b.last_ok ? b.last_ok->relight_latency_s.value_or(-1) : -1);
  w.gauge("map_full_latency_seconds", "From the last successful build's capture to its first full composite; -1 none.",
          b.last_ok ? b.last_ok->full_latency_s.value_or(-1) : -1);

  w.family("output_files_written_total", "counter", "Composites written by a files output.");
  for (const FilesOutputStatus& f : s.files) w.sample(static_cast<double>(f.written), {{"dir", f.dir}});
  w.family("output_files_skipped_total", "counter", "Composites a files output skipped while busy.");
  for (const FilesOutputStatus& f : s.files) w.sample(static_cast<double>(f.skipped), {{"dir", f.dir}});
  w.family("config_reloads_total", "counter", "Configuration reloads, by result.");
  w.sample(static_cast<double>(s.reloads_ok), {{"result", "ok"}});
  w.sample(static_cast<double>(s.reloads_failed), {{"result", "failed"}});
  w.counter("errors_total", "Errors reported since start.", static_cast<double>(s.errors_total));
  return w.text();
}

}  // namespace omnilux
