#include "uvms/coop/retune.hpp"

#include <stdexcept>

namespace uvms::coop {

icat::HierarchySpec constrainedRetuneSpec(const icat::HierarchyModel& own, int objectLevel) {
  if (objectLevel < 0 || objectLevel >= own.numLevels())
    throw std::invalid_argument("constrained re-tune: object level " + std::to_string(objectLevel) +
                                " outside the hierarchy");
  icat::HierarchySpec spec = own.spec();
  icat::LevelSpec top;
  top.name = "cooperation_constraint";
  while (own.levelIndex(top.name) >= 0) top.name += "_";
  top.rows = 6;
  top.reg = own.level(objectLevel).reg;
  spec.levels.insert(spec.levels.begin(), top);
  return spec;
}

Status constrainedRetune(const icat::HierarchyModel& retuneModel, icat::HierarchyData& r,
                         const icat::HierarchyData& own, ConstMatrixRef Jt, const Vector6& xc) noexcept {
  if (r.level.size() != own.level.size() + 1 || Jt.rows() != 6 || Jt.cols() != retuneModel.dof()) {
    r.ydot.setZero();
    return Status::SizeMismatch;
  }
  r.level[0].J = Jt;
  r.level[0].a.setOnes();
  r.level[0].xref = xc;
  r.transition(0) = 1.0;
  for (std::size_t k = 0; k < own.level.size(); ++k) {
    const auto e = static_cast<Eigen::Index>(k);
    if (r.level[k + 1].J.rows() != own.level[k].J.rows()) {
      r.ydot.setZero();
      return Status::SizeMismatch;
    }
    r.level[k + 1].J = own.level[k].J;
    r.level[k + 1].a = own.level[k].a;
    r.level[k + 1].xref = own.level[k].xref;
    r.transition(e + 1) = own.transition(e);
  }
  return icat::solve(retuneModel, r);
}

}  // namespace uvms::coop
