// Random test problems for the icat tests (synthetic hierarchies with mixed activations).
#pragma once
#include <random>
#include <string>
#include <vector>

#include "uvms/icat/hierarchy.hpp"

namespace uvms::icat::testing {

inline HierarchySpec makeSpec(int dof, const std::vector<int>& rows, double w = 10.0) {
  HierarchySpec s;
  s.dof = dof;
  s.w = w;
  for (std::size_t k = 0; k < rows.size(); ++k) s.levels.push_back({"L" + std::to_string(k), rows[k], {}});
  return s;
}

// Random J ~ N(0,1); activations: ~1/4 exactly 1, ~1/4 exactly 0, the rest uniform in (0,1); never
// a whole level zero; references ~ N(0,1).
inline void randomInputs(const HierarchyModel& model, HierarchyData& data, std::mt19937& rng,
                         bool allowPartial = true) {
  std::normal_distribution<double> n01(0.0, 1.0);
  std::uniform_real_distribution<double> u01(0.0, 1.0);
  for (int k = 0; k < model.numLevels(); ++k) {
    auto& l = data.level[static_cast<std::size_t>(k)];
    for (Eigen::Index i = 0; i < l.J.size(); ++i) l.J.data()[i] = n01(rng);
    for (Eigen::Index i = 0; i < l.xref.size(); ++i) l.xref(i) = n01(rng);
    bool any = false;
    for (Eigen::Index i = 0; i < l.a.size(); ++i) {
      const double p = u01(rng);
      if (p < 0.25)
        l.a(i) = 1.0;
      else if (p < 0.5)
        l.a(i) = 0.0;
      else
        l.a(i) = allowPartial ? 0.02 + 0.96 * u01(rng) : 1.0;
      any = any || l.a(i) > 0.0;
    }
    if (!any) l.a(0) = allowPartial ? 0.5 : 1.0;
  }
}

inline double relErr(const Matrix& a, const Matrix& b) {
  const double n = std::max(1.0, b.norm());
  return (a - b).norm() / n;
}

}  // namespace uvms::icat::testing
