// Actions over one unified hierarchy with smooth transitions (algorithm.md 3.5).
#include "uvms/icat/actions.hpp"

#include <cmath>
#include <set>
#include <stdexcept>

#include "uvms/icat/bells.hpp"

namespace uvms::icat {

ActionModel::ActionModel(const HierarchyModel& hierarchy, std::vector<ActionSpec> actions,
                         double transitionTime)
    : numLevels_(hierarchy.numLevels()), transitionTime_(transitionTime) {
  if (!std::isfinite(transitionTime) || transitionTime <= 0.0)
    throw std::invalid_argument("actions: transition time must be finite and > 0 (got " +
                                std::to_string(transitionTime) + ")");
  membership_.setZero(numLevels_, static_cast<Eigen::Index>(actions.size()));
  std::set<std::string> seen;
  for (std::size_t j = 0; j < actions.size(); ++j) {
    const ActionSpec& a = actions[j];
    if (a.name.empty()) throw std::invalid_argument("action " + std::to_string(j) + ": empty name");
    if (!seen.insert(a.name).second) throw std::invalid_argument("action '" + a.name + "': duplicate name");
    for (const std::string& l : a.levels) {
      const int k = hierarchy.levelIndex(l);
      if (k < 0) throw std::invalid_argument("action '" + a.name + "': unknown level '" + l + "'");
      if (membership_(k, static_cast<Eigen::Index>(j)) != 0.0)
        throw std::invalid_argument("action '" + a.name + "': level '" + l + "' listed twice");
      membership_(k, static_cast<Eigen::Index>(j)) = 1.0;
    }
    names_.push_back(a.name);
  }
}

int ActionModel::actionIndex(const std::string& name) const noexcept {
  for (std::size_t j = 0; j < names_.size(); ++j)
    if (names_[j] == name) return static_cast<int>(j);
  return -1;
}

bool ActionModel::contains(int action, int level) const noexcept {
  if (action < 0 || action >= numActions() || level < 0 || level >= numLevels_) return false;
  return membership_(level, action) != 0.0;
}

ActionState::ActionState(const ActionModel& model) {
  start_.setZero(model.numLevels());
  goal_.setZero(model.numLevels());
}

Status ActionState::evaluate(const ActionModel& model, double t, VectorRef aT) const noexcept {
  if (aT.size() != model.numLevels() || start_.size() != model.numLevels()) return Status::SizeMismatch;
  if (!std::isfinite(t)) {
    aT.setZero();
    return Status::NonFiniteInput;
  }
  const double s = incBell(t - switchTime_, 0.0, model.transitionTime());
  aT = start_ + (goal_ - start_) * s;
  return Status::Ok;
}

bool ActionState::inTransition(const ActionModel& model, double t) const noexcept {
  return t - switchTime_ < model.transitionTime() && (goal_ - start_).cwiseAbs().maxCoeff() > 0.0;
}

Status ActionState::setAction(const ActionModel& model, int index, double t, bool transition) noexcept {
  if (index < -1 || index >= model.numActions()) return Status::UnknownName;
  if (!std::isfinite(t)) return Status::NonFiniteInput;
  if (start_.size() != model.numLevels()) return Status::SizeMismatch;
  // Ramp from the current value (a switch during a running transition does not jump).
  const double s = incBell(t - switchTime_, 0.0, model.transitionTime());
  start_ = start_ + (goal_ - start_) * s;
  for (int k = 0; k < model.numLevels(); ++k) goal_(k) = model.contains(index, k) ? 1.0 : 0.0;
  if (!transition) start_ = goal_;
  switchTime_ = t;
  current_ = index;
  return Status::Ok;
}

}  // namespace uvms::icat
