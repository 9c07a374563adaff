#include "pipeline/map/stereo.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <optional>

#include <Eigen/Geometry>

namespace omnilux {
namespace {

constexpr double kRadPerDeg = std::numbers::pi / 180.0;
// Two features of one surface seen from two places a few decimetres apart differ in
// radiance by far less than a factor 4 (non-Lambertian glints aside).
constexpr double kMaxLogRadianceDiff = 1.3862943611198906;  // log(4)
// Patches of one surface point seen from two places a few decimetres apart correlate
// well; a checker corner of the other phase, or another thing, does not.
constexpr float kMinPatchNcc = 0.6f;
// A rule decides only when its best is clearly better than the runner-up: the best
// score at most this fraction of the second's.
constexpr double kDecisiveRatio = 0.7;

struct Candidate {
  int j = -1;
  double residual_rad = 0;  // worse of the two angular residuals of the midpoint
  ClosestApproach ca;
};

// A lamp's corner is a blob corner in both views (a corner near it gives way to it), so
// it never pairs with a plain corner: one whose ray happens to pass near it, nearly
// parallel, would win the nearest-pixel rule and put the lamp far beyond the room.
bool kinds_compatible(FeatureKind a, FeatureKind b) { return a == b; }

// How unlike two features look: their patches' correlation distance plus their
// brightness difference (log).
double dissimilarity(const Feature& a, const Feature& b) {
  return (1.0 - patch_ncc(a, b)) + std::abs(a.log_radiance - b.log_radiance);
}

// Index into `c` of the smallest score, if it is decisive against the runner-up.
template <class Score>
std::optional<std::size_t> decisive_min(const std::vector<Candidate>& c, Score score) {
  std::size_t best = 0;
  double b1 = std::numeric_limits<double>::infinity();
  double b2 = b1;
  for (std::size_t k = 0; k < c.size(); ++k) {
    const double v = score(c[k]);
    if (v < b1) {
      b2 = b1;
      b1 = v;
      best = k;
    } else if (v < b2) {
      b2 = v;
    }
  }
  if (b1 <= kDecisiveRatio * b2) return best;
  return std::nullopt;
}

}  // namespace

namespace {

// The surface around a lamp feature: plain corners matched within kDepthPriorRadiusRel
// of the image's width of it in FEV1, at least kDepthPriorMinPoints of them; their
// median range from C1. A lamp's candidate further than kDepthPriorMaxLog (in log range)
// from it is not on that surface.
constexpr double kDepthPriorRadiusRel = 0.08;
constexpr std::size_t kDepthPriorMinPoints = 3;
constexpr double kDepthPriorMaxLog = 0.2231435513142098;  // log(1.25)

// The angle between two rays that meet at `ca`.
double parallax_of(const Ray& r1, const Ray& r2, const ClosestApproach& ca) {
  return std::atan2(std::sqrt(ca.sin2), r1.direction.dot(r2.direction));
}

// Only matches that triangulate (parallax at least `min_parallax`) count.
template <class Choices>
std::optional<double> surface_range(const std::vector<Feature>& f1, const Choices& choice, const Eigen::Vector2d& at,
                                    double radius, const std::vector<std::optional<Ray>>& rays1,
                                    const std::vector<std::optional<Ray>>& rays2, double min_parallax) {
  std::vector<double> ranges;
  for (std::size_t i = 0; i < f1.size(); ++i) {
    if (f1[i].blob >= 0 || !choice[i] || choice[i]->c.ca.parallel) continue;
    if (parallax_of(*rays1[i], *rays2[choice[i]->c.j], choice[i]->c.ca) < min_parallax) continue;
    if ((f1[i].pixel - at).norm() <= radius) ranges.push_back(choice[i]->c.ca.t);
  }
  if (ranges.size() < kDepthPriorMinPoints) return std::nullopt;
  std::nth_element(ranges.begin(), ranges.begin() + static_cast<std::ptrdiff_t>(ranges.size() / 2), ranges.end());
  return ranges[ranges.size() / 2];
}

}  // namespace

ClosestApproach closest_approach(const Ray& l1, const Ray& l2) {
  ClosestApproach out;
  const Eigen::Vector3d& v1 = l1.direction;
  const Eigen::Vector3d& v2 = l2.direction;
  const Eigen::Vector3d w = l2.origin - l1.origin;  // C2 − C1
  // |v1 × v2|² directly, not 1 − (v1·v2)², which cancels catastrophically near parallel.
  out.sin2 = v1.cross(v2).squaredNorm();
  if (out.sin2 < kParallelSin2) {
    out.parallel = true;
    out.distance = (w - w.dot(v1) * v1).norm();  // distance of C2 from the line L1
    out.midpoint = 0.5 * (l1.origin + l2.origin);
    return out;
  }
  const double a = v1.dot(v2);
  const double b1 = w.dot(v1);
  const double b2 = w.dot(v2);
  out.t = (b1 - a * b2) / out.sin2;  // Eq. 5
  out.s = (a * b1 - b2) / out.sin2;  // Eq. 6
  const Eigen::Vector3d p1 = l1.at(out.t);
  const Eigen::Vector3d p2 = l2.at(out.s);
  out.distance = (p1 - p2).norm();
  out.midpoint = 0.5 * (p1 + p2);
  return out;
}

namespace {

// One stereo pass: the features, their rays and the angular limits every step uses.
struct StereoPass {
  const std::vector<Feature>& f1;
  const std::vector<Feature>& f2;
  std::vector<std::optional<Ray>> rays1;
  std::vector<std::optional<Ray>> rays2;
  double tol = 0;  // rad
  double tan_tol = 0;
  double min_parallax = 0;  // rad
};

struct MatchChoice {
  Candidate c;
  MatchRule rule;
};
using MatchChoices = std::vector<std::optional<MatchChoice>>;

std::vector<std::optional<Ray>> rays_of(const std::vector<Feature>& f, const FisheyeCamera& cam) {
  std::vector<std::optional<Ray>> rays;
  rays.reserve(f.size());
  for (const auto& feature : f) rays.push_back(cam.ray(feature.pixel));
  return rays;
}

// FEV2 feature j as a candidate of FEV1 feature i: within the angular tolerance, in
// front of both cameras, alike. Sets `behind` when the pair would meet behind a camera.
std::optional<Candidate> candidate(const StereoPass& pass, std::size_t i, std::size_t j, bool& behind) {
  const Feature& a = pass.f1[i];
  const Feature& b = pass.f2[j];
  if (!pass.rays2[j] || !kinds_compatible(a.kind, b.kind)) return std::nullopt;
  if (std::abs(a.log_radiance - b.log_radiance) > kMaxLogRadianceDiff) return std::nullopt;
  const Ray& r1 = *pass.rays1[i];
  const Ray& r2 = *pass.rays2[j];
  // The geometry first: most pairs miss the angular tolerance, and the patches'
  // correlation costs more than the rays' closest approach.
  const ClosestApproach ca = closest_approach(r1, r2);
  double residual = 0;
  if (ca.parallel) {
    // Consistent with a point at infinity: the angle between the rays, split.
    if (!(r1.direction.dot(r2.direction) > 0)) return std::nullopt;  // anti-parallel: never
    residual = 0.5 * std::atan2(std::sqrt(ca.sin2), r1.direction.dot(r2.direction));
    if (residual > pass.tol) return std::nullopt;
  } else {
    const double half = 0.5 * ca.distance;
    if (!(ca.t > 0 && ca.s > 0)) {
      // In front of neither or one camera only: a point behind a camera.
      if (half <= pass.tan_tol * std::max(std::abs(ca.t), std::abs(ca.s)) && patch_ncc(a, b) >= kMinPatchNcc) {
        behind = true;
      }
      return std::nullopt;
    }
    // atan2(half, min(t, s)) > tol without the arc tangents, for the many that fail.
    if (half > pass.tan_tol * std::min(ca.t, ca.s)) return std::nullopt;
    residual = std::max(std::atan2(half, ca.t), std::atan2(half, ca.s));
    if (residual > pass.tol) return std::nullopt;
  }
  if (patch_ncc(a, b) < kMinPatchNcc) return std::nullopt;
  // A lamp is in the room, never at infinity: a pair of its rays too close to
  // parallel is another lamp's image that the baseline happens to shift onto it.
  if (a.blob >= 0 && parallax_of(r1, r2, ca) < pass.min_parallax) return std::nullopt;
  return Candidate{static_cast<int>(j), residual, ca};
}

// Per FEV2 feature, the FEV1 feature whose ray comes closest (for mutual best).
std::vector<int> closest_fev1_of_each_fev2(const std::vector<std::vector<Candidate>>& cand1, std::size_t n2) {
  std::vector<int> best_of2(n2, -1);
  std::vector<double> best_res(n2, std::numeric_limits<double>::infinity());
  for (std::size_t i = 0; i < cand1.size(); ++i) {
    for (const auto& c : cand1[i]) {
      if (c.residual_rad < best_res[c.j]) {
        best_res[c.j] = c.residual_rad;
        best_of2[c.j] = static_cast<int>(i);
      }
    }
  }
  return best_of2;
}

// The rule that picks one of FEV1 feature i's candidates, if one decides. A lamp's
// feature (`lamp`) is chosen after every plain corner, whose depths are its prior.
std::optional<MatchChoice> choose_candidate(const StereoPass& pass, const FisheyeCamera& cam1, std::size_t i,
                                            const std::vector<Candidate>& c, const std::vector<int>& best_of2,
                                            const MatchChoices& chosen, bool lamp) {
  const Feature& a = pass.f1[i];
  if (lamp && c.size() > 1) {
    if (const auto prior = surface_range(pass.f1, chosen, a.pixel, kDepthPriorRadiusRel * cam1.intrinsics().width,
                                         pass.rays1, pass.rays2, pass.min_parallax)) {
      if (auto best = decisive_min(c, [&](const Candidate& x) { return std::abs(std::log(x.ca.t / *prior)); })) {
        if (std::abs(std::log(c[*best].ca.t / *prior)) <= kDepthPriorMaxLog) {
          return MatchChoice{c[*best], MatchRule::kDepthPrior};
        }
      }
    }
  }
  // The only candidate is the choice; when another feature chose the same FEV2
  // feature, the most alike of them keeps it later. (A strip lamp's row runs along the
  // baseline, so every corner of it meets every other's ray at some depth; the one the
  // patches allow is then the only candidate of its feature, but not the only feature
  // of that candidate, and its ray need not be the candidate's closest.)
  if (c.size() == 1) return MatchChoice{c[0], MatchRule::kUnique};
  if (auto k = decisive_min(c, [&](const Candidate& x) { return (pass.f2[x.j].pixel - a.pixel).norm(); })) {
    return MatchChoice{c[*k], MatchRule::kNearestPixel};
  }
  // Mutual best: i's closest ray is j and j's closest ray is i.
  const auto best = std::min_element(c.begin(), c.end(), [](const Candidate& x, const Candidate& y) {
    return x.residual_rad < y.residual_rad;
  });
  if (best_of2[best->j] == static_cast<int>(i)) return MatchChoice{*best, MatchRule::kMutualBest};
  if (auto k = decisive_min(c, [&](const Candidate& x) { return dissimilarity(a, pass.f2[x.j]); })) {
    return MatchChoice{c[*k], MatchRule::kRadiance};
  }
  return std::nullopt;
}

// One FEV1 feature per FEV2 feature: the most alike keeps it, by the patches'
// correlation distance, the brightness difference and the rays' residual against the
// tolerance. (Not by the residual alone: features in one plane with the baseline, a
// lamp row along it, all meet each other's rays.)
std::vector<int> owners_of_fev2(const StereoPass& pass, const MatchChoices& choice) {
  const auto owner_score = [&](std::size_t i) {
    const Candidate& c = choice[i]->c;
    return dissimilarity(pass.f1[i], pass.f2[c.j]) + c.residual_rad / pass.tol;
  };
  std::vector<int> owner(pass.f2.size(), -1);
  for (std::size_t i = 0; i < pass.f1.size(); ++i) {
    if (!choice[i]) continue;
    int& o = owner[choice[i]->c.j];
    if (o < 0 || owner_score(i) < owner_score(static_cast<std::size_t>(o))) o = static_cast<int>(i);
  }
  return owner;
}

// One FEV1 lamp, one FEV2 lamp: the one most of its matched features chose.
std::map<int, int> lamp_correspondence(const StereoPass& pass, const MatchChoices& choice,
                                       const std::vector<int>& owner) {
  std::map<int, std::map<int, int>> votes;  // FEV1 blob -> FEV2 blob -> features
  for (std::size_t i = 0; i < pass.f1.size(); ++i) {
    if (choice[i] && pass.f1[i].blob >= 0 && owner[choice[i]->c.j] == static_cast<int>(i)) {
      ++votes[pass.f1[i].blob][pass.f2[choice[i]->c.j].blob];
    }
  }
  std::map<int, int> lamp_of;  // FEV1 blob -> its FEV2 blob
  for (const auto& [blob, counts] : votes) {
    lamp_of[blob] = std::max_element(counts.begin(), counts.end(), [](const auto& a, const auto& b) {
                      return a.second < b.second || (a.second == b.second && a.first > b.first);
                    })->first;
  }
  return lamp_of;
}

void count_rule(MatchRule rule, MapBuildStats& stats) {
  switch (rule) {
    case MatchRule::kUnique: ++stats.matched_unique; break;
    case MatchRule::kDepthPrior: ++stats.matched_by_depth_prior; break;
    case MatchRule::kNearestPixel: ++stats.matched_by_nearest_pixel; break;
    case MatchRule::kMutualBest: ++stats.matched_by_mutual_best; break;
    case MatchRule::kRadiance: ++stats.matched_by_radiance; break;
  }
}

}  // namespace

std::vector<StereoPoint> match_and_triangulate(const std::vector<Feature>& f1, const FisheyeCamera& cam1,
                                               const std::vector<Feature>& f2, const FisheyeCamera& cam2,
                                               const MapOptions& options, MapBuildStats& stats) {
  const double tol = options.stereo_angle_tol_deg * kRadPerDeg;
  const StereoPass pass{f1, f2, rays_of(f1, cam1), rays_of(f2, cam2), tol, std::tan(tol),
                        options.min_parallax_deg * kRadPerDeg};

  std::vector<std::vector<Candidate>> cand1(f1.size());
  std::vector<char> behind1(f1.size(), 0);
  for (std::size_t i = 0; i < f1.size(); ++i) {
    if (!pass.rays1[i]) continue;
    for (std::size_t j = 0; j < f2.size(); ++j) {
      bool behind = false;
      if (auto c = candidate(pass, i, j, behind)) cand1[i].push_back(*c);
      if (behind) behind1[i] = 1;
    }
  }
  for (const auto& c : cand1) stats.candidate_pairs += static_cast<int>(c.size());
  const std::vector<int> best_of2 = closest_fev1_of_each_fev2(cand1, f2.size());

  // Plain corners first: a lamp's features then look at the depth they give around it.
  MatchChoices choice(f1.size());
  for (const bool lamps : {false, true}) {
    for (std::size_t i = 0; i < f1.size(); ++i) {
      if ((f1[i].blob >= 0) != lamps) continue;
      if (cand1[i].empty()) {
        if (behind1[i]) ++stats.rejected_behind;
        continue;
      }
      choice[i] = choose_candidate(pass, cam1, i, cand1[i], best_of2, choice, lamps);
      if (!choice[i]) ++stats.rejected_ambiguous;
    }
  }

  const std::vector<int> owner = owners_of_fev2(pass, choice);
  std::map<int, int> lamp_of = lamp_correspondence(pass, choice, owner);
  std::vector<StereoPoint> points;
  for (std::size_t i = 0; i < f1.size(); ++i) {
    if (!choice[i]) continue;
    const Candidate& c = choice[i]->c;
    if (owner[c.j] != static_cast<int>(i)) {
      ++stats.rejected_ambiguous;
      continue;
    }
    if (f1[i].blob >= 0 && lamp_of[f1[i].blob] != f2[c.j].blob) {
      ++stats.rejected_other_lamp;
      continue;
    }
    const double parallax = parallax_of(*pass.rays1[i], *pass.rays2[c.j], c.ca);
    if (c.ca.parallel || parallax < pass.min_parallax) {
      ++stats.rejected_parallel;
      continue;
    }
    count_rule(choice[i]->rule, stats);
    StereoPoint p;
    p.feature1 = static_cast<int>(i);
    p.feature2 = c.j;
    p.point = c.ca.midpoint;
    p.parallax_rad = parallax;
    p.ray_distance_m = c.ca.distance;
    p.range1_m = c.ca.t;
    p.range2_m = c.ca.s;
    p.rule = choice[i]->rule;
    points.push_back(p);
  }
  return points;
}

}  // namespace omnilux
