// Task interface (TSID style): a task reads the model/data of the current cycle and writes a plain
// TaskOutput (Jacobian, activation, reference, value, error) that any solver consumes. Tasks are built
// at configuration (all buffers sized there) and updated in the control cycle without allocation.
//
// Conventions (algorithm.md sections 1, 3):
//   * J is rows x dof with respect to ydot = [qdot_a; (qdot_b;) nu; omega] (vehicle twist on <v>).
//   * activation = internal activation (section 3.1, bells) x user mask A_ext (0/1, default 1), per row.
//     The action-transition scalar a_T is NOT included (the hierarchy applies it per level).
//   * reference = xdot_bar per row, already saturated; 0 for a row whose internal activation is 0.
//   * value = the task variable x per row (for Cartesian equality tasks: position and rotation vector
//     of the controlled frame, for logging).
//   * error = target - value per row (inequality: x* - x with x* of section 3.1; equality: e of 5.7).
#pragma once
#include <array>
#include <string>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"
#include "uvms/model/uvms_model.hpp"

namespace uvms::tasks {

using uvms::UvmsData;
using uvms::UvmsModel;

// Maximum number of partner vehicles a context can carry (vehicle-vehicle distance task).
inline constexpr int kMaxPartners = 8;

// Per-cycle inputs of tasks that do not come from the robot's own kinematics.
struct TaskContext {
  double t = 0.0;                                        // controller time [s]
  Isometry wTg = Isometry::Identity();                   // goal frame of the object <o> (world, NED)
  std::array<Vector3, kMaxPartners> partner_position{};  // partner vehicle origins, world frame
  int num_partners = 0;                                  // slots 0 .. num_partners-1 in use
  // A slot in use whose position is not known this cycle (e.g. its last message is too old): the task
  // row of that slot is inactive, and the other slots keep their partners (and latched d(0)).
  std::array<bool, kMaxPartners> partner_missing{};
};

// Plain result of one task; sized once by Task::allocate().
struct TaskOutput {
  Matrix J;                        // rows x dof
  Vector activation;               // rows: internal activation x user mask
  Vector reference;                // rows: xdot_bar
  Vector value;                    // rows: task variable
  Vector error;                    // rows: target - value
  void resize(int rows, int dof);  // configuration time only (allocates)
  void setZero() noexcept;         // the safe state: everything zero
};

enum class TaskKind { Equality, Inequality };

class Task {
 public:
  virtual ~Task() = default;
  Task(const Task&) = delete;
  Task& operator=(const Task&) = delete;

  const std::string& name() const noexcept { return name_; }
  const std::string& type() const noexcept { return type_; }
  int rows() const noexcept { return rows_; }
  int dof() const noexcept { return dof_; }
  TaskKind kind() const noexcept { return kind_; }

  // User mask A_ext (one 0/1 entry per row, default all ones). Allocation-free; SizeMismatch if the
  // size differs from rows(), InvalidArgument if an entry is not in [0, 1].
  const Vector& mask() const noexcept { return mask_; }
  Status setMask(ConstVectorRef mask) noexcept;

  // Allocates an output of the right size (configuration time).
  TaskOutput makeOutput() const;

  // One cycle: value, Jacobian, internal activation, then target and reference (activation first,
  // section 3.1), then activation *= mask. Never allocates, never throws. On a non-finite input or
  // result the output is zeroed and Status::NonFiniteInput returned; a wrongly sized output gives
  // SizeMismatch.
  Status update(const UvmsModel& model, const UvmsData& data, const TaskContext& ctx,
                TaskOutput& out) noexcept;

  // Clears internal state latched during a run (e.g. the initial distance of vehicle_distance).
  virtual void reset() noexcept {}

  // Number of partner-position slots of the context this task reads (vehicle_distance: its
  // `partners`; 0: the task does not use partner positions).
  virtual int partnerSlots() const noexcept { return 0; }

  // The bound x_M / x_m (algorithm.md 3.1) of inequality row `row` as this task uses it (e.g. for run
  // metrics: horizontal_attitude's max, vehicle_distance's latched d_m); NaN when the task has no
  // single bound for the row or it is not known yet.
  virtual double rowBound(int row) const noexcept;

 protected:
  Task(std::string name, std::string type, int rows, int dof, TaskKind kind);
  // Implemented by each task; out is correctly sized; the caller applies the mask and checks finiteness.
  virtual Status compute(const UvmsModel& model, const UvmsData& data, const TaskContext& ctx,
                         TaskOutput& out) noexcept = 0;

 private:
  std::string name_, type_;
  int rows_, dof_;
  TaskKind kind_;
  Vector mask_;
};

}  // namespace uvms::tasks
