#include "render/embree_scene.h"

#include <algorithm>
#include <array>
#include <mutex>
#include <string>
#include <vector>

#include <embree3/rtcore.h>

#include "core/error.h"
#include "core/log.h"

namespace omnilux {
namespace {

// The last error Embree reported on this thread (Embree calls the error function on
// the thread whose call failed).
thread_local std::string last_embree_error;

void on_embree_error(void*, RTCError code, const char* message) {
  last_embree_error = std::to_string(static_cast<int>(code)) + ": " + (message ? message : "(no message)");
  module_logger("render")->error("Embree error {}", last_embree_error);
}

// One device for the process: Embree devices own thread pools and caches, and scenes of
// different devices cannot be mixed anyway.
std::shared_ptr<RTCDeviceTy> shared_device() {
  static std::mutex mutex;
  static std::weak_ptr<RTCDeviceTy> cache;
  std::lock_guard lock(mutex);
  if (auto device = cache.lock()) return device;
  RTCDevice raw = rtcNewDevice(nullptr);
  if (!raw) {
    throw Error(ErrorCode::kRuntime,
                "cannot create an Embree device (error " + std::to_string(static_cast<int>(rtcGetDeviceError(nullptr))) +
                    ")");
  }
  rtcSetDeviceErrorFunction(raw, on_embree_error, nullptr);
  std::shared_ptr<RTCDeviceTy> device(raw, [](RTCDevice d) { rtcReleaseDevice(d); });
  cache = device;
  return device;
}

void fill_ray(const TraceRay& in, RTCRay& out) {
  out.org_x = in.origin.x();
  out.org_y = in.origin.y();
  out.org_z = in.origin.z();
  out.dir_x = in.direction.x();
  out.dir_y = in.direction.y();
  out.dir_z = in.direction.z();
  out.tnear = in.t_near;
  out.tfar = in.t_far;
  out.time = 0.0f;
  out.mask = 0xFFFFFFFFu;
  out.id = 0;
  out.flags = 0;
}

void fill_ray_hit(const TraceRay& in, RTCRayHit& out) {
  fill_ray(in, out.ray);
  out.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  out.hit.primID = RTC_INVALID_GEOMETRY_ID;
  out.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
}

RayHit read_hit(const RTCRayHit& in) {
  RayHit out;
  if (in.hit.geomID == RTC_INVALID_GEOMETRY_ID) return out;
  out.t = in.ray.tfar;
  out.geometry_id = in.hit.geomID;
  out.primitive_id = in.hit.primID;
  out.u = in.hit.u;
  out.v = in.hit.v;
  out.normal = Eigen::Vector3f(in.hit.Ng_x, in.hit.Ng_y, in.hit.Ng_z);
  return out;
}

RTCIntersectContext make_context(bool coherent) {
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  context.flags = coherent ? RTC_INTERSECT_CONTEXT_FLAG_COHERENT : RTC_INTERSECT_CONTEXT_FLAG_INCOHERENT;
  return context;
}

// Rays go to Embree in chunks of this many, converted on the stack.
constexpr std::size_t kStreamChunk = 64;

}  // namespace

struct EmbreeScene::Impl {
  std::shared_ptr<RTCDeviceTy> device;
  RTCScene scene = nullptr;
  std::vector<std::uint32_t> triangle_counts;
  std::vector<bool> enabled;
  bool committed = false;

  ~Impl() {
    if (scene) rtcReleaseScene(scene);
  }

  void require_committed() const {
    if (!committed) throw Error(ErrorCode::kInternal, "EmbreeScene queried before commit()");
  }
  void require_geometry(std::uint32_t id) const {
    if (id >= triangle_counts.size()) {
      throw Error(ErrorCode::kInvalidArgument, "EmbreeScene: no geometry with id " + std::to_string(id));
    }
  }
};

EmbreeScene::EmbreeScene() : impl_(std::make_unique<Impl>()) {
  impl_->device = shared_device();
  impl_->scene = rtcNewScene(impl_->device.get());
  if (!impl_->scene) throw Error(ErrorCode::kRuntime, "cannot create an Embree scene: " + last_embree_error);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_HIGH);
  rtcSetSceneFlags(impl_->scene, RTC_SCENE_FLAG_ROBUST);
}

EmbreeScene::~EmbreeScene() = default;
EmbreeScene::EmbreeScene(EmbreeScene&&) noexcept = default;
EmbreeScene& EmbreeScene::operator=(EmbreeScene&&) noexcept = default;

std::uint32_t EmbreeScene::add_triangle_mesh(std::span<const Eigen::Vector3f> vertices,
                                             std::span<const Eigen::Vector3i> triangles) {
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) {
      const int index = triangles[i][k];
      if (index < 0 || static_cast<std::size_t>(index) >= vertices.size()) {
        throw Error(ErrorCode::kInvalidArgument, "EmbreeScene: triangle " + std::to_string(i) + " has vertex index " +
                                                     std::to_string(index) + " outside the " +
                                                     std::to_string(vertices.size()) + " vertices");
      }
    }
  }
  // Embree asserts on a non-finite vertex, and its float bounds overflow far before
  // float's range ends: the inputs are checked upstream, this is the last wall.
  constexpr float kMaxVertexM = 1e7f;
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    const Eigen::Vector3f& v = vertices[i];
    if (!v.allFinite() || v.cwiseAbs().maxCoeff() > kMaxVertexM) {
      throw Error(ErrorCode::kInvalidInput, "EmbreeScene: vertex " + std::to_string(i) + " (" + std::to_string(v.x()) +
                                                ", " + std::to_string(v.y()) + ", " + std::to_string(v.z()) +
                                                ") is not finite or more than 1e7 m from the origin");
    }
  }
  RTCGeometry geometry = rtcNewGeometry(impl_->device.get(), RTC_GEOMETRY_TYPE_TRIANGLE);
  // Embree pads these buffers as its SIMD loads need.
  auto* vertex_data = static_cast<float*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), vertices.size()));
  auto* index_data = static_cast<unsigned*>(rtcSetNewGeometryBuffer(
      geometry, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(unsigned), triangles.size()));
  if ((!vertex_data && !vertices.empty()) || (!index_data && !triangles.empty())) {
    rtcReleaseGeometry(geometry);
    throw Error(ErrorCode::kRuntime, "EmbreeScene: cannot allocate a mesh buffer: " + last_embree_error);
  }
  for (std::size_t i = 0; i < vertices.size(); ++i) {
    vertex_data[3 * i + 0] = vertices[i].x();
    vertex_data[3 * i + 1] = vertices[i].y();
    vertex_data[3 * i + 2] = vertices[i].z();
  }
  for (std::size_t i = 0; i < triangles.size(); ++i) {
    for (int k = 0; k < 3; ++k) index_data[3 * i + k] = static_cast<unsigned>(triangles[i][k]);
  }
  rtcCommitGeometry(geometry);
  const std::uint32_t id = rtcAttachGeometry(impl_->scene, geometry);
  rtcReleaseGeometry(geometry);
  // Ids are dense from 0 as long as nothing is detached, which this wrapper never does.
  if (id != impl_->triangle_counts.size()) {
    throw Error(ErrorCode::kInternal, "EmbreeScene: Embree returned geometry id " + std::to_string(id) +
                                          ", expected " + std::to_string(impl_->triangle_counts.size()));
  }
  impl_->triangle_counts.push_back(static_cast<std::uint32_t>(triangles.size()));
  impl_->enabled.push_back(true);
  impl_->committed = false;
  return id;
}

void EmbreeScene::set_enabled(std::uint32_t geometry_id, bool enabled) {
  impl_->require_geometry(geometry_id);
  if (impl_->enabled[geometry_id] == enabled) return;
  RTCGeometry geometry = rtcGetGeometry(impl_->scene, geometry_id);
  if (enabled) {
    rtcEnableGeometry(geometry);
  } else {
    rtcDisableGeometry(geometry);
  }
  impl_->enabled[geometry_id] = enabled;
  impl_->committed = false;
}

bool EmbreeScene::enabled(std::uint32_t geometry_id) const {
  impl_->require_geometry(geometry_id);
  return impl_->enabled[geometry_id];
}

void EmbreeScene::commit() {
  last_embree_error.clear();
  rtcCommitScene(impl_->scene);
  const RTCError error = rtcGetDeviceError(impl_->device.get());
  if (error != RTC_ERROR_NONE) {
    throw Error(ErrorCode::kRuntime, "EmbreeScene: building the scene failed: " +
                                         (last_embree_error.empty() ? std::to_string(static_cast<int>(error))
                                                                    : last_embree_error));
  }
  impl_->committed = true;
}

bool EmbreeScene::committed() const { return impl_->committed; }

std::uint32_t EmbreeScene::geometry_count() const { return static_cast<std::uint32_t>(impl_->triangle_counts.size()); }

std::uint32_t EmbreeScene::triangle_count(std::uint32_t geometry_id) const {
  impl_->require_geometry(geometry_id);
  return impl_->triangle_counts[geometry_id];
}

RayHit EmbreeScene::intersect(const TraceRay& ray) const {
  impl_->require_committed();
  RTCIntersectContext context = make_context(false);
  RTCRayHit rayhit;
  fill_ray_hit(ray, rayhit);
  rtcIntersect1(impl_->scene, &context, &rayhit);
  return read_hit(rayhit);
}

void EmbreeScene::intersect(std::span<const TraceRay> rays, std::span<RayHit> hits, bool coherent) const {
  impl_->require_committed();
  if (hits.size() != rays.size()) {
    throw Error(ErrorCode::kInvalidArgument, "EmbreeScene::intersect: " + std::to_string(rays.size()) + " rays but " +
                                                 std::to_string(hits.size()) + " hits");
  }
  RTCIntersectContext context = make_context(coherent);
  std::array<RTCRayHit, kStreamChunk> chunk;
  for (std::size_t start = 0; start < rays.size(); start += kStreamChunk) {
    const std::size_t n = std::min(kStreamChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i) fill_ray_hit(rays[start + i], chunk[i]);
    rtcIntersect1M(impl_->scene, &context, chunk.data(), static_cast<unsigned>(n), sizeof(RTCRayHit));
    for (std::size_t i = 0; i < n; ++i) hits[start + i] = read_hit(chunk[i]);
  }
}

bool EmbreeScene::occluded(const TraceRay& ray) const {
  impl_->require_committed();
  RTCIntersectContext context = make_context(false);
  RTCRay r;
  fill_ray(ray, r);
  rtcOccluded1(impl_->scene, &context, &r);
  // Embree marks an occluded ray by setting tfar to -inf.
  return r.tfar < 0.0f;
}

void EmbreeScene::occluded(std::span<const TraceRay> rays, std::span<std::uint8_t> occluded, bool coherent) const {
  impl_->require_committed();
  if (occluded.size() != rays.size()) {
    throw Error(ErrorCode::kInvalidArgument, "EmbreeScene::occluded: " + std::to_string(rays.size()) +
                                                 " rays but " + std::to_string(occluded.size()) + " results");
  }
  RTCIntersectContext context = make_context(coherent);
  std::array<RTCRay, kStreamChunk> chunk;
  for (std::size_t start = 0; start < rays.size(); start += kStreamChunk) {
    const std::size_t n = std::min(kStreamChunk, rays.size() - start);
    for (std::size_t i = 0; i < n; ++i) fill_ray(rays[start + i], chunk[i]);
    rtcOccluded1M(impl_->scene, &context, chunk.data(), static_cast<unsigned>(n), sizeof(RTCRay));
    for (std::size_t i = 0; i < n; ++i) occluded[start + i] = chunk[i].tfar < 0.0f ? 1 : 0;
  }
}

}  // namespace omnilux
