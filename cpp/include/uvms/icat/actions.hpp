// Actions (mission phases) over one unified hierarchy and their smooth transitions (algorithm.md 3.5).
//
// An action is a named subset of the hierarchy's levels. ActionState keeps, per level, the value at
// the last switch (a_start) and the goal (1 if the level is in the new action, else 0), so a switch
// that arrives while a transition is still running ramps from the *current* value (no jump):
//   a_T(t) = a_start + (a_goal - a_start) IncBell(t - t_switch; 0, T_tr).
// At construction the state is the empty action (every a_T = 0): the first setAction() ramps in.
// Time is always an argument; there is no clock inside.
#pragma once
#include <string>
#include <vector>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/icat/hierarchy.hpp"

namespace uvms::icat {

struct ActionSpec {
  std::string name;
  std::vector<std::string> levels;  // names of levels of the hierarchy
};

// Validated, immutable. Throws std::invalid_argument naming the action and the problem (empty or
// duplicate action name, unknown or repeated level name, transitionTime <= 0 or not finite).
class ActionModel {
 public:
  ActionModel(const HierarchyModel& hierarchy, std::vector<ActionSpec> actions, double transitionTime = 1.0);

  int numActions() const noexcept { return static_cast<int>(names_.size()); }
  int numLevels() const noexcept { return numLevels_; }
  double transitionTime() const noexcept { return transitionTime_; }
  const std::string& name(int action) const { return names_[static_cast<std::size_t>(action)]; }
  // Index of the named action, or -1.
  int actionIndex(const std::string& name) const noexcept;
  // 1 if level is in action, else 0 (action -1 = the empty action).
  bool contains(int action, int level) const noexcept;
  // membership(level, action) as a 0/1 matrix (numLevels x numActions).
  const Matrix& membership() const noexcept { return membership_; }

 private:
  std::vector<std::string> names_;
  Matrix membership_;
  int numLevels_ = 0;
  double transitionTime_ = 1.0;
};

class ActionState {
 public:
  explicit ActionState(const ActionModel& model);  // empty action, a_T = 0 everywhere

  // Switch to action `index` at time t. transition = false switches instantaneously (discontinuous,
  // for tests and baselines). Returns UnknownName for a bad index, NonFiniteInput for a non-finite t
  // (state unchanged in both cases). Allocation-free.
  Status setAction(const ActionModel& model, int index, double t, bool transition = true) noexcept;

  // Writes a_T(t) of every level into aT (numLevels entries). Non-finite t -> NonFiniteInput and aT = 0;
  // wrong size -> SizeMismatch. Times before the last switch hold the start value.
  Status evaluate(const ActionModel& model, double t, VectorRef aT) const noexcept;

  int current() const noexcept { return current_; }  // -1 = empty action
  double switchTime() const noexcept { return switchTime_; }
  // True while a transition started at the last switch is still running at time t.
  bool inTransition(const ActionModel& model, double t) const noexcept;

 private:
  Vector start_;
  Vector goal_;
  double switchTime_ = 0.0;
  int current_ = -1;
};

}  // namespace uvms::icat
