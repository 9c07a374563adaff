#include "sim/sim_scene.h"

#include <algorithm>
#include <cmath>
#include <numbers>
#include <optional>

#include "core/error.h"
#include "core/log.h"
#include "core/rotation.h"
#include "sim/random.h"
#include "sim/textures.h"

namespace omnilux {
namespace {

Eigen::Vector3f to_vec(const Rgb& c) {
  return Eigen::Vector3f(static_cast<float>(c[0]), static_cast<float>(c[1]), static_cast<float>(c[2]));
}

Eigen::Vector3d to_point(const std::array<double, 3>& p) { return {p[0], p[1], p[2]}; }

// Builds the panels of a scene in a fixed order, so ids and seeds are reproducible.
class Builder {
 public:
  Builder(const SceneOptions& o, std::vector<Panel>& panels, std::vector<EmitterTruth>& emitters)
      : o_(o), panels_(panels), emitters_(emitters) {}

  Panel& add(std::string name, PanelRole role, const Eigen::Vector3d& origin, const Eigen::Vector3d& eu,
             const Eigen::Vector3d& ev) {
    Panel p;
    p.name = std::move(name);
    p.role = role;
    p.origin = origin;
    p.edge_u = eu;
    p.edge_v = ev;
    panels_.push_back(std::move(p));
    return panels_.back();
  }

  // A seed per painted surface: the scene's seed and the panel's index.
  std::uint64_t paint_seed() const { return sim::hash(static_cast<std::uint64_t>(o_.seed), 0x9A17, panels_.size()); }

  void room() {
    const RoomOptions& r = o_.room;
    const double x0 = r.min_m[0], y0 = r.min_m[1], z0 = r.min_m[2];
    const double sx = r.size_m[0], sy = r.size_m[1], sz = r.size_m[2];
    const double x1 = x0 + sx, y1 = y0 + sy, z1 = z0 + sz;
    const double texel = o_.lighting.texel_m;

    {
      const std::uint64_t seed = paint_seed();
      Panel& floor = add("floor", PanelRole::kRoom, {x0, y0, z0}, {sx, 0, 0}, {0, sy, 0});
      floor.albedo = Eigen::Vector3f::Ones();
      floor.albedo_texture = paint_floor(r.floor, sx, sy, r.floor_albedo, texel, seed);
    }
    {
      const std::uint64_t seed = paint_seed();
      const bool open = r.ceiling == CeilingStyle::kOpen;
      Panel& top = add(open ? "sky" : "ceiling", PanelRole::kRoom, {x0, y1, z1}, {sx, 0, 0}, {0, -sy, 0});
      if (open) {
        top.kind = PanelKind::kSky;
        top.emission = to_vec(o_.sky.radiance);
      } else {
        top.albedo = Eigen::Vector3f::Ones();
        top.albedo_texture = paint_ceiling(r.ceiling, sx, sy, r.ceiling_albedo, texel, seed);
      }
    }
    // Walls, counter-clockwise from the south (y = min); U runs left to right seen from
    // inside the room, V up.
    struct WallGeometry {
      const char* name;
      Eigen::Vector3d origin, eu;
    };
    const WallGeometry walls[] = {
        {"wall_south", {x1, y0, z0}, {-sx, 0, 0}},
        {"wall_east", {x1, y1, z0}, {0, -sy, 0}},
        {"wall_north", {x0, y1, z0}, {sx, 0, 0}},
        {"wall_west", {x0, y0, z0}, {0, sy, 0}},
    };
    const double perimeter = 2 * (sx + sy);
    int posters_left = r.posters;
    for (int i = 0; i < 4; ++i) {
      const WallGeometry& w = walls[i];
      const Eigen::Vector3d ev(0, 0, sz);
      WallPaint paint;
      paint.width_m = w.eu.norm();
      paint.height_m = sz;
      paint.style = r.walls;
      paint.albedo = r.wall_albedo;
      paint.posters = i == 3 ? posters_left
                             : std::min(posters_left, static_cast<int>(std::lround(r.posters * paint.width_m / perimeter)));
      posters_left -= paint.posters;
      paint.whiteboard = i == 1;
      paint.door = r.door && i == 0;
      paint.door_u_m = 0.62 * paint.width_m;
      const Eigen::Vector3d n = w.eu.cross(ev).normalized();
      const Eigen::Vector3d eu_unit = w.eu.normalized();
      for (const WindowOptions& win : o_.windows) {
        const Eigen::Vector3d d = to_point(win.center_m) - w.origin;
        if (std::abs(d.dot(n)) > 0.05) continue;  // not on this wall
        const double u = d.dot(eu_unit), v = d.z();
        paint.keep_out.push_back({u - win.size_m[0] / 2, v - win.size_m[1] / 2, u + win.size_m[0] / 2,
                                  v + win.size_m[1] / 2});
      }
      const std::uint64_t seed = paint_seed();
      Panel& wall = add(w.name, PanelRole::kRoom, w.origin, w.eu, ev);
      wall.albedo = Eigen::Vector3f::Ones();
      wall.albedo_texture = paint_wall(paint, texel, seed);
    }
  }

  // A rectangle in the frame of `rotation_deg`, shining towards its -z: U along -x, V
  // along +y of that frame, so a window in a wall reads upright from the room.
  void oriented(const std::array<double, 3>& center, const std::array<double, 2>& size,
                const std::array<double, 3>& rotation_deg, double behind, Eigen::Vector3d& origin,
                Eigen::Vector3d& eu, Eigen::Vector3d& ev) const {
    const Eigen::Matrix3d R = rotation_from_euler_deg(rotation_deg);
    eu = -size[0] * R.col(0);
    ev = size[1] * R.col(1);
    origin = to_point(center) + behind * R.col(2) - 0.5 * eu - 0.5 * ev;
  }

  void emitter_truth(const Panel& p, const std::string& kind, const Rgb& radiance) {
    EmitterTruth t;
    t.name = p.name;
    t.kind = kind;
    t.corners = {p.point(0, 0), p.point(1, 0), p.point(1, 1), p.point(0, 1)};
    t.normal = p.normal();
    t.radiance = {radiance[0], radiance[1], radiance[2]};
    emitters_.push_back(t);
  }

  void lamps() {
    constexpr double kHousingGap = 0.01;  // the fixture sits this far behind the diffuser
    for (std::size_t i = 0; i < o_.lamps.size(); ++i) {
      const LampOptions& l = o_.lamps[i];
      Eigen::Vector3d origin, eu, ev;
      if (l.housing_margin_m > 0) {
        const std::array<double, 2> housing = {l.size_m[0] + 2 * l.housing_margin_m,
                                               l.size_m[1] + 2 * l.housing_margin_m};
        oriented(l.center_m, housing, l.rotation_deg, kHousingGap, origin, eu, ev);
        Panel& h = add(l.name + "_housing", PanelRole::kRoom, origin, eu, ev);
        h.albedo = Eigen::Vector3f::Constant(0.12f);
      }
      oriented(l.center_m, l.size_m, l.rotation_deg, 0.0, origin, eu, ev);
      Panel& lamp = add(l.name, PanelRole::kRoom, origin, eu, ev);
      lamp.kind = PanelKind::kLamp;
      lamp.source_index = static_cast<int>(i);
      lamp.emission = to_vec(l.radiance);
      emitter_truth(lamp, "lamp", l.radiance);
    }
  }

  void windows() {
    for (std::size_t i = 0; i < o_.windows.size(); ++i) {
      const WindowOptions& w = o_.windows[i];
      Eigen::Vector3d origin, eu, ev;
      oriented(w.center_m, w.size_m, w.rotation_deg, 0.0, origin, eu, ev);
      WindowPaint paint = paint_window(w, o_.lighting.texel_m);
      Panel& p = add(w.name, PanelRole::kRoom, origin, eu, ev);
      p.kind = PanelKind::kWindow;
      p.source_index = static_cast<int>(i);
      p.albedo = Eigen::Vector3f::Ones();
      p.albedo_texture = std::move(paint.albedo);
      p.emission = to_vec(w.radiance);
      p.emission_mask = std::move(paint.emission_mask);
      for (const SurfaceRect& pane : paint.panes) {
        p.emitting_rects.emplace_back(pane.u0 / w.size_m[0], pane.v0 / w.size_m[1], pane.u1 / w.size_m[0],
                                      pane.v1 / w.size_m[1]);
      }
      emitter_truth(p, "window", w.radiance);
    }
  }

  // The four vertical sides of a box (outward normals) and optionally its top, textured
  // by `paint` when given.
  void box(const std::string& name, PanelRole role, const Eigen::Vector2d& center, const Eigen::Vector2d& size,
           double z0, double z1, double yaw_deg, bool top, const Eigen::Vector3f& albedo, bool labelled) {
    const double yaw = yaw_deg * std::numbers::pi / 180;
    const Eigen::Vector3d ex(std::cos(yaw), std::sin(yaw), 0), ey(-std::sin(yaw), std::cos(yaw), 0);
    const Eigen::Vector3d c(center.x(), center.y(), z0), up(0, 0, z1 - z0);
    const double a = size.x() / 2, b = size.y() / 2;
    struct Side {
      const char* suffix;
      Eigen::Vector3d origin, eu;
    };
    const Side sides[] = {
        {"_px", c + a * ex - b * ey, 2 * b * ey},
        {"_py", c + a * ex + b * ey, -2 * a * ex},
        {"_nx", c - a * ex + b * ey, -2 * b * ey},
        {"_ny", c - a * ex - b * ey, 2 * a * ex},
    };
    auto finish = [&](Panel& p, double w, double h, std::uint64_t seed) {
      p.albedo = labelled ? Eigen::Vector3f::Ones() : albedo;
      if (labelled) {
        p.albedo_texture =
            paint_label(w, h, {albedo.x(), albedo.y(), albedo.z()}, std::min(o_.lighting.texel_m, 0.004), seed);
      }
    };
    for (const Side& s : sides) {
      const std::uint64_t seed = paint_seed();
      Panel& p = add(name + s.suffix, role, s.origin, s.eu, up);
      finish(p, s.eu.norm(), z1 - z0, seed);
    }
    if (top) {
      const std::uint64_t seed = paint_seed();
      Panel& p = add(name + "_top", role, c - a * ex - b * ey + up, 2 * a * ex, 2 * b * ey);
      finish(p, 2 * a, 2 * b, seed);
    }
  }

  std::size_t table() {
    const TableOptions& t = o_.table;
    const double x0 = t.center_m[0] - t.size_m[0] / 2, y0 = t.center_m[1] - t.size_m[1] / 2;
    const std::uint64_t seed = paint_seed();
    const std::size_t top_index = panels_.size();
    Panel& top = add("table_top", PanelRole::kTableTop, {x0, y0, 0}, {t.size_m[0], 0, 0}, {0, t.size_m[1], 0});
    top.albedo = Eigen::Vector3f::Ones();
    // Finer than the walls: the viewport sees the table from a metre away.
    top.albedo_texture = paint_wood(t.size_m[0], t.size_m[1], t.albedo, std::min(o_.lighting.texel_m, kTableTexelM), seed);
    Panel& under = add("table_under", PanelRole::kTablePart, {x0, y0 + t.size_m[1], -t.thickness_m},
                       {t.size_m[0], 0, 0}, {0, -t.size_m[1], 0});
    under.albedo = to_vec(t.albedo) * 0.8f;
    box("table_edge", PanelRole::kTablePart, {t.center_m[0], t.center_m[1]}, {t.size_m[0], t.size_m[1]},
        -t.thickness_m, 0, 0, false, to_vec(t.albedo) * 0.7f, false);
    if (t.legs) {
      constexpr double kLeg = 0.05, kInset = 0.06;
      for (int i = 0; i < 4; ++i) {
        const double lx = t.center_m[0] + (i % 2 ? 1 : -1) * (t.size_m[0] / 2 - kInset);
        const double ly = t.center_m[1] + (i / 2 ? 1 : -1) * (t.size_m[1] / 2 - kInset);
        box("table_leg" + std::to_string(i + 1), PanelRole::kTablePart, {lx, ly}, {kLeg, kLeg}, o_.room.min_m[2],
            -t.thickness_m, 0, false, Eigen::Vector3f::Constant(0.3f), false);
      }
    }
    return top_index;
  }

  void objects() {
    for (const BoxOptions& b : o_.objects) {
      box(b.name, PanelRole::kOnTable, {b.center_m[0], b.center_m[1]}, {b.size_m[0], b.size_m[1]}, 0, b.size_m[2],
          b.yaw_deg, true, to_vec(b.albedo), true);
    }
  }

 private:
  const SceneOptions& o_;
  std::vector<Panel>& panels_;
  std::vector<EmitterTruth>& emitters_;
};

std::string problems_text(const Problems& problems) {
  std::string out;
  for (const Problem& p : problems) out += (out.empty() ? "" : "; ") + p.field + ": " + p.message;
  return out;
}

}  // namespace

SimScene::SimScene(SceneOptions options) : options_(std::move(options)), board_(options_.board) {
  if (const Problems problems = options_.validate(); !problems.empty()) {
    throw Error(ErrorCode::kInvalidInput, "invalid scene '" + options_.name + "': " + problems_text(problems));
  }
  Builder builder(options_, panels_, emitters_);
  builder.room();
  builder.lamps();
  builder.windows();
  table_top_ = builder.table();
  builder.objects();

  for (std::size_t i = 0; i < panels_.size(); ++i) {
    Eigen::Vector3f vertices[4];
    Eigen::Vector3i triangles[2];
    panel_triangles(panels_[i], vertices, triangles);
    const std::uint32_t id = geometry_.add_triangle_mesh(vertices, triangles);
    if (id != i) throw Error(ErrorCode::kInternal, "SimScene: geometry ids must follow panel indices");
  }
  geometry_.commit();
  bake_stats_ = bake_lighting(panels_, geometry_, options_.lighting, static_cast<std::uint64_t>(options_.seed));
  module_logger("sim")->info("scene '{}': {} panels, light baked in {:.2f} s ({} rays)", options_.name,
                             panels_.size(), bake_stats_.seconds, bake_stats_.rays);
}

Eigen::Vector3f SimScene::shade(const TraceRay& ray, const RayHit& hit, bool board) const {
  if (!hit.hit()) return Eigen::Vector3f::Zero();
  const Panel& panel = panels_[hit.geometry_id];
  if (ray.direction.cast<double>().dot(panel.normal()) >= 0) return Eigen::Vector3f::Zero();
  const Eigen::Vector2d uv = panel_uv(static_cast<int>(hit.primitive_id), hit.u, hit.v);
  if (board && panel.role == PanelRole::kTableTop) {
    const Eigen::Vector3d p = panel.point(uv.x(), uv.y());
    if (const std::optional<float> r = board_.reflectance(p.x(), p.y())) {
      return panel.irradiance_at(uv.x(), uv.y()) * (*r * static_cast<float>(std::numbers::inv_pi));
    }
  }
  return panel.radiance(uv.x(), uv.y());
}

namespace {

// The radiance of the held card where `ray` meets it before `t_hit` (the scene's first
// hit), or nothing where the ray passes it. Its back (not printed, never turned to the
// viewport) is black, as a panel's.
std::optional<Eigen::Vector3f> held_board_radiance(const HeldBoard& held, const BoardPrint& print,
                                                   const TraceRay& ray, float t_hit) {
  const Eigen::Vector3d o = ray.origin.cast<double>(), d = ray.direction.cast<double>();
  const Eigen::Vector3d n = held.pose.rotation.col(2);
  const double facing = n.dot(d);
  if (facing == 0) return std::nullopt;
  const double t = n.dot(held.pose.translation - o) / facing;
  if (!(t > ray.t_near) || !(t < std::min(ray.t_far, t_hit))) return std::nullopt;
  const Eigen::Vector3d q = held.pose.to_board(o + t * d);
  const Eigen::Vector2d half = print.half_size();
  if (std::abs(q.x()) > half.x() || std::abs(q.y()) > half.y()) return std::nullopt;
  if (facing > 0) return Eigen::Vector3f::Zero();
  const std::optional<float> r = print.reflectance(q.x(), q.y());
  if (!r) return std::nullopt;
  const double u = (q.x() + half.x()) / (2 * half.x()), v = (q.y() + half.y()) / (2 * half.y());
  return Eigen::Vector3f(held.card.irradiance_at(u, v) * (*r * static_cast<float>(std::numbers::inv_pi)));
}

}  // namespace

void SimScene::trace(std::span<const TraceRay> rays, std::span<Eigen::Vector3f> radiance, bool board,
                     bool coherent, const HeldBoard* held) const {
  if (radiance.size() != rays.size()) {
    throw Error(ErrorCode::kInvalidArgument, "SimScene::trace: as many radiance values as rays are needed");
  }
  std::vector<RayHit> hits(rays.size());
  geometry_.intersect(rays, hits, coherent);
  for (std::size_t i = 0; i < rays.size(); ++i) {
    const std::optional<Eigen::Vector3f> card = held ? held_board_radiance(*held, board_, rays[i], hits[i].t)
                                                     : std::nullopt;
    radiance[i] = card ? *card : shade(rays[i], hits[i], board);
  }
}

Eigen::Vector3f SimScene::trace(const TraceRay& ray, bool board, const HeldBoard* held) const {
  const RayHit hit = geometry_.intersect(ray);
  if (held) {
    if (const std::optional<Eigen::Vector3f> card = held_board_radiance(*held, board_, ray, hit.t)) return *card;
  }
  return shade(ray, hit, board);
}

HeldBoard SimScene::hold_board(const BoardPose& pose, std::uint64_t seed) const {
  HeldBoard held;
  held.pose = pose;
  const Eigen::Vector2d half = board_.half_size();
  Panel& card = held.card;
  card.name = "held_board";
  card.origin = pose.to_world(Eigen::Vector3d(-half.x(), -half.y(), 0));
  card.edge_u = pose.rotation.col(0) * (2 * half.x());
  card.edge_v = pose.rotation.col(1) * (2 * half.y());
  card.albedo = Eigen::Vector3f::Ones();  // the print's reflectance is applied where the card is seen
  card.irradiance = gather_lightmap(panels_, geometry_, card, options_.lighting, seed);
  return held;
}

}  // namespace omnilux
