// control::Controller: one UVMS agent's task-priority controller, built from a mission YAML.
// It owns the model and data (vehicle YAML referenced by the mission), the tasks (built through the
// registry), the unified iCAT hierarchy (levels), the actions (TRANSPORT, POSITIONING, ...) with their
// transitions (algorithm.md 3.5) and the configured phase-switch rule (5.11).
//
// Per cycle: update(t, state) = prepare(t, state) + solve(). prepare() runs the kinematics and every
// task, stacks each level's J, activation and reference into the hierarchy data, applies the phase-switch
// rule and evaluates a_T per level; solve() runs the iCAT hierarchy. Cooperation code (two-run, section
// 7) calls prepare() and then reads hierarchyData() (per-level J, a, xref, a_T) and data() (tool Jacobian
// J, S) instead of solve(). Neither allocates nor throws. Non-finite state or time -> NonFiniteInput and
// ydot = 0; a failed task or solve -> its status and ydot = 0.
//
// Mission YAML layout (config/mission_single.yaml documents every key):
//   vehicle: FILE (relative to the mission file)   goal: {position, rpy_deg}   start: {...}
//   solver: {weight, damping: {lambda, eta}}  tasks: [{name, type, ...}]
//   levels: [{name, tasks: [...], lambda, eta, always_active}]   (always_active: a_T = 1 in every action
//           and during every transition, for physical constraints such as the rigid grasp)  actions:
//           {transition_time, initial, list: [{name, levels}]}
//   phase_switch: {from, to, task, position_error_below}
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/tasks/registry.hpp"
#include "uvms/tasks/task.hpp"

namespace uvms::icat {
class HierarchyModel;
class HierarchyData;
class ActionModel;
class ActionState;
}  // namespace uvms::icat

namespace uvms::control {

using uvms::UvmsState;

// TRANSPORT -> POSITIONING when the position error of the object task is below the threshold.
struct PhaseSwitchRule {
  bool enabled = false;
  int from_action = -1;
  int to_action = -1;
  int task = -1;                      // index of the object-pose task whose ||e_p|| is tested
  double position_error_below = 1.5;  // m
};

class Controller {
 public:
  // Loads the mission (and the vehicle YAML it references). Throws tasks::ConfigError (a
  // std::invalid_argument) naming the file, the key and the problem.
  explicit Controller(const std::string& mission_file);
  Controller(const std::string& mission_file, const tasks::TaskRegistry& registry);
  ~Controller();
  Controller(Controller&&) noexcept;
  Controller& operator=(Controller&&) noexcept;

  // ---- configuration ----
  const std::string& missionFile() const noexcept;
  const UvmsModel& model() const noexcept;
  const UvmsData& data() const noexcept;
  int dof() const noexcept;
  const UvmsState& startState() const noexcept;  // the mission's start (vehicle YAML or mission `start`)
  const Isometry& defaultGoal() const noexcept;  // the mission's `goal`

  // ---- per-cycle inputs (allocation-free) ----
  tasks::TaskContext& context() noexcept;
  const tasks::TaskContext& context() const noexcept;
  void setGoal(const Isometry& wTg) noexcept;
  Status setPartnerPositions(const Vector3* positions,
                             int count) noexcept;  // InvalidArgument if > kMaxPartners
  // Same with one flag per slot: missing[i] = true leaves slot i in use but unknown this cycle (its
  // task rows inactive; positions[i] is then not read).
  Status setPartnerPositions(const Vector3* positions, const bool* missing, int count) noexcept;
  // Partner-position slots of the tasks (the smallest positive partnerSlots() of any task; 0 when no
  // task uses partner positions).
  int partnerSlots() const noexcept;

  // ---- cycle ----
  Status update(double t, const UvmsState& state) noexcept;  // result in ydot()
  Status update(double t, const UvmsState& state, VectorRef ydot) noexcept;
  Status prepare(double t, const UvmsState& state) noexcept;
  Status solve() noexcept;
  const Vector& ydot() const noexcept;
  Status lastStatus() const noexcept;

  // ---- tasks (logging) ----
  int numTasks() const noexcept;
  const tasks::Task& task(int i) const noexcept;
  tasks::Task& task(int i) noexcept;  // e.g. setMask()
  const tasks::TaskOutput& taskOutput(int i) const noexcept;
  int taskLevel(int i) const noexcept;                    // level index of task i
  int taskRowOffset(int i) const noexcept;                // first row of task i inside its level
  int taskIndex(const std::string& name) const noexcept;  // -1 if absent

  // ---- levels / hierarchy (two-run and cooperation) ----
  int numLevels() const noexcept;
  const std::string& levelName(int k) const noexcept;
  const icat::HierarchyModel& hierarchyModel() const noexcept;
  const icat::HierarchyData& hierarchyData() const noexcept;
  icat::HierarchyData& hierarchyData() noexcept;
  int objectTaskIndex() const noexcept;  // the object-pose task (-1 if none)

  // ---- actions and transitions ----
  int numActions() const noexcept;
  const std::string& actionName(int a) const noexcept;
  int actionIndex(const std::string& name) const noexcept;  // -1 if absent
  int currentAction() const noexcept;                       // -1 before the first prepare()
  double lastSwitchTime() const noexcept;                   // time of the latest action switch
  double transitionTime() const noexcept;
  bool inTransition() const noexcept;              // a_T of some level strictly between 0 and 1
  const Vector& levelTransition() const noexcept;  // a_T per level of the last prepare()
  Status setAction(int action, double t, bool transition = true) noexcept;
  const PhaseSwitchRule& phaseSwitch() const noexcept;
  const icat::ActionModel& actionModel() const noexcept;
  const icat::ActionState& actionState() const noexcept;

  // Back to the configured initial state (empty action, no switch yet). Not for the control cycle
  // (it rebuilds the action state).
  void reset() noexcept;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace uvms::control
