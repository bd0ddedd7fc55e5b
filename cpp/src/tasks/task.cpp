// Task base: sizing, mask, and the update wrapper that enforces the safe-output contract.
#include "uvms/tasks/task.hpp"

#include <limits>

#include "uvms/core/finite.hpp"

namespace uvms::tasks {

void TaskOutput::resize(int rows, int dof) {
  J.setZero(rows, dof);
  activation.setZero(rows);
  reference.setZero(rows);
  value.setZero(rows);
  error.setZero(rows);
}

void TaskOutput::setZero() noexcept {
  J.setZero();
  activation.setZero();
  reference.setZero();
  value.setZero();
  error.setZero();
}

Task::Task(std::string name, std::string type, int rows, int dof, TaskKind kind)
    : name_(std::move(name)), type_(std::move(type)), rows_(rows), dof_(dof), kind_(kind) {
  mask_.setOnes(rows);
}

Status Task::setMask(ConstVectorRef mask) noexcept {
  if (mask.size() != rows_) return Status::SizeMismatch;
  for (Eigen::Index i = 0; i < mask.size(); ++i)
    if (!(mask(i) >= 0.0 && mask(i) <= 1.0)) return Status::InvalidArgument;
  mask_ = mask;
  return Status::Ok;
}

double Task::rowBound(int) const noexcept {
  return std::numeric_limits<double>::quiet_NaN();
}

TaskOutput Task::makeOutput() const {
  TaskOutput out;
  out.resize(rows_, dof_);
  return out;
}

Status Task::update(const UvmsModel& model, const UvmsData& data, const TaskContext& ctx,
                    TaskOutput& out) noexcept {
  if (out.J.rows() != rows_ || out.J.cols() != dof_ || out.activation.size() != rows_ ||
      out.reference.size() != rows_ || out.value.size() != rows_ || out.error.size() != rows_)
    return Status::SizeMismatch;
  Status s = compute(model, data, ctx, out);
  if (!ok(s)) {
    out.setZero();
    return s;
  }
  out.activation.array() *= mask_.array();
  if (!allFinite(out.J) || !allFinite(out.activation) || !allFinite(out.reference) || !allFinite(out.value) ||
      !allFinite(out.error)) {
    out.setZero();
    return Status::NonFiniteInput;
  }
  return Status::Ok;
}

}  // namespace uvms::tasks
