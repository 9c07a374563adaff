// The [render] error budget: pick the cheapest irradiance method and dome frequency
// whose estimated relative irradiance error stays within irradiance_rel_error, per
// object, and log the choice with its estimate.
//
// Estimates are measured, not modelled: at six points on each object's bounding sphere
// (normals ±x, ±y, ±z), with the objects' shadows, each method's irradiance against the
// near-field uniform dome at kBudgetReferenceFrequency (the converged reference; for a
// field with measured bright patches, the map, importance at that frequency, whose
// bright part is the measured flux itself): max over the points of max over channels of
// |E - E_ref|, over the largest max(E_ref) of the six points. Relative to the object's
// light, not to each point's: the point facing the table under an object gets a
// fortieth of the light of the brightest, and its own relative error (2 % on the lab,
// the rest under 0.6 %) asked for ν = 32 where ν = 14 shades as well. The frequencies
// of kBudgetFrequencies are tried from the coarsest; at the first one where every
// object has a method within the budget, each object takes the one among them that
// traced the fewest rays at the test points (SH9 none, the distant environment only
// shadow rays, then importance and the uniform dome). When no frequency meets the
// budget, the finest is used with each object's most accurate method, and a warning
// says so. The frequency must also hold the table's shadow ratio (Eq. 17) within the
// budget, as the mean absolute error over those of twelve points on the table plane
// (z = 0) around each object's foot (out to three bounding radii) that either ratio
// puts in shadow: the dome's frequency sets the table's sum too. With a budget of 0 the options' dome frequency is used with the options'
// method (importance by default).
#pragma once

#include <string>
#include <vector>

#include "render/light_integrator.h"
#include "render/render_options.h"

namespace omnilux {

// The frequencies the budget chooses among, cheapest first.
inline constexpr int kBudgetFrequencies[] = {3, 4, 6, 8, 10, 14, 16, 24, 32};
inline constexpr int kBudgetReferenceFrequency = 64;

struct MethodChoice {
  int dome_frequency = 14;
  std::vector<IrradianceMethod> methods;     // per object
  std::vector<double> estimated_rel_error;   // per object (0 when not estimated)
  std::vector<double> rays_per_point;        // per object, at the test points (0 when not estimated)
  double table_ratio_error = 0;              // the shadow ratio's mean absolute error at the table test points
  bool met = true;                           // false: the budget could not be met
  std::string summary;                       // for the log
};

MethodChoice choose_methods(const RadianceField& field, const ObjectScene& objects, const RenderOptions& options);

}  // namespace omnilux
