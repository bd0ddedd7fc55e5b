// The iCAT task-priority solver: one level (algorithm.md 2.3) and the whole hierarchy with the final
// damping level (2.4), optional tpik-style incremental saturation (2.5).
//
// Pinocchio style: an immutable HierarchyModel (validated at configuration, throws there) and a
// mutable HierarchyData holding the per-level inputs, the outputs and all workspace, allocated once.
// solve() allocates nothing, locks nothing, throws nothing.
//
// Usage:
//   HierarchySpec spec; spec.dof = 13; spec.levels = {{"joint_limits", 7, {}}, {"tool", 6, {}}};
//   HierarchyModel model(spec);
//   HierarchyData data(model);
//   data.level[0].J = ...; data.level[0].a = ...; data.level[0].xref = ...;   // sizes fixed
//   data.transition(k) = a_T of level k (ActionState::evaluate writes it; default 1)
//   Status s = solve(model, data);  // data.ydot
#pragma once
#include <memory>
#include <string>
#include <vector>

#include "uvms/core/status.hpp"
#include "uvms/core/types.hpp"

namespace uvms::icat {

struct Regularisation {
  double lambda = 1e-4;  // maximum damping (at singular value 0)
  double eta = 1e-2;     // singular value (of the normal matrix) above which there is no damping
};

struct LevelSpec {
  std::string name;
  int rows = 0;
  Regularisation reg;
};

// tpik incremental saturation (algorithm.md 2.5). Off by default. When enabled, upper (>= 0) and
// lower (<= 0) have dof entries each. It makes the map xref -> ydot nonlinear: never use it in the
// first run of the two-run scheme.
struct SaturationSpec {
  bool enabled = false;
  Vector upper;
  Vector lower;
};

struct HierarchySpec {
  int dof = 0;
  std::vector<LevelSpec> levels;
  double w = 10.0;           // control-direction regularisation weight (w = 1: tpik-compatible)
  Regularisation damping;    // final "minimum velocity" level (J = I, A = I, xref = 0)
  bool dampingLevel = true;  // false: no final damping level (tpik behaviour)
  SaturationSpec saturation;
};

// Validated, immutable description. The constructor throws std::invalid_argument with a message
// naming the offending level / field (dof <= 0, rows <= 0, duplicate or empty names, lambda < 0,
// eta < 0, w < 0, saturation bounds of the wrong size or sign).
class HierarchyModel {
 public:
  explicit HierarchyModel(HierarchySpec spec);

  int dof() const noexcept { return spec_.dof; }
  int numLevels() const noexcept { return static_cast<int>(spec_.levels.size()); }
  const LevelSpec& level(int k) const { return spec_.levels[static_cast<std::size_t>(k)]; }
  int rows(int k) const noexcept { return spec_.levels[static_cast<std::size_t>(k)].rows; }
  int maxRows() const noexcept { return maxRows_; }
  int totalRows() const noexcept { return totalRows_; }
  // Index of the level with this name, or -1 when there is none.
  int levelIndex(const std::string& name) const noexcept;
  double w() const noexcept { return spec_.w; }
  const Regularisation& damping() const noexcept { return spec_.damping; }
  bool hasDampingLevel() const noexcept { return spec_.dampingLevel; }
  const SaturationSpec& saturation() const noexcept { return spec_.saturation; }
  const HierarchySpec& spec() const noexcept { return spec_; }

 private:
  HierarchySpec spec_;
  int maxRows_ = 0;
  int totalRows_ = 0;
};

// Inputs of one level: J (rows x dof), a = per-row activation in [0, 1] (already internal x mask;
// the level's transition activation a_T is applied by solve()), xref (rows).
struct LevelInput {
  Matrix J;
  Vector a;
  Vector xref;
};

// Workspace of one iCAT level for a given dof and maximum rows per level. Used by levelOperators()
// (general Q, e.g. the two-run scheme and the Python `level`). Allocated once in the constructor.
class LevelWorkspace {
 public:
  LevelWorkspace(int dof, int maxRows);
  int dof() const noexcept { return dof_; }
  int maxRows() const noexcept { return maxRows_; }

  // Outputs of the last levelOperators() call, valid in the top-left rows x rows / dof x rows blocks.
  Matrix W;   // maxRows x maxRows: W = G X1
  Matrix K;   // dof x maxRows:     K = Q X2 W
  Matrix X2;  // dof x maxRows

  // Internal workspace (do not use).
  struct Impl;
  struct ImplDeleter {
    void operator()(Impl* p) const noexcept;
  };
  std::unique_ptr<Impl, ImplDeleter> impl;

 private:
  int dof_ = 0;
  int maxRows_ = 0;
};

// One iCAT level with an arbitrary Q (algorithm.md 2.3): computes W, X2, K = Q X2 W into ws and
// replaces Q by Q (I - X2 G), G = J Q. The caller applies rho <- rho + K (xref - J rho) (equivalently
// rho <- T rho + K xref with T = I - K J). J is m x N (m <= ws.maxRows(), N = ws.dof()), a has m
// entries in [0, 1] (the diagonal of A), Q is N x N. An all-zero a is an exact no-op (K = 0, Q kept).
// Returns SizeMismatch / InvalidArgument / NonFiniteInput without touching Q on bad input.
Status levelOperators(ConstMatrixRef J, ConstVectorRef a, MatrixRef Q, const Regularisation& reg, double w,
                      LevelWorkspace& ws) noexcept;

// Mutable per-solve state: inputs, outputs, workspace (all sized by the model at construction).
class HierarchyData {
 public:
  explicit HierarchyData(const HierarchyModel& model);
  HierarchyData(const HierarchyData& other);  // deep copy (allocates: not for the cycle)
  HierarchyData& operator=(const HierarchyData& other);
  HierarchyData(HierarchyData&&) noexcept = default;
  HierarchyData& operator=(HierarchyData&&) noexcept = default;
  ~HierarchyData() = default;

  std::vector<LevelInput> level;  // one per level, sizes fixed: J rows x dof, a rows, xref rows
  Vector transition;              // a_T per level (default 1)
  Vector ydot;                    // output (dof); zero after any error

  // Diagnostics of the last solve: per-level rho after the level (dof x numLevels) and the number
  // of levels actually processed (all-zero activations are skipped).
  Matrix rhoAfterLevel;
  int levelsProcessed = 0;

  // Internal workspace (do not use).
  struct Workspace;
  struct WorkspaceDeleter {
    void operator()(Workspace* w) const noexcept;
  };
  std::unique_ptr<Workspace, WorkspaceDeleter> ws;
};

// Solves the whole hierarchy (levels in order, then the damping level if configured) into data.ydot.
// Allocation-free, lock-free, noexcept. NaN/Inf in any J, a, xref or transition -> NonFiniteInput,
// an activation outside [0, 1] -> InvalidArgument, a resized input -> SizeMismatch; ydot is zero then.
Status solve(const HierarchyModel& model, HierarchyData& data) noexcept;

// Reference implementation of the same hierarchy with the plain formulas of algorithm.md 2.3 (full
// SVD pinv_reg on the N x N normal matrices, dense Q). Allocates: for tests and benchmarks only.
// form: Matlab = closed form rho = T rho + Q X2 W xref; Tpik = incremental with saturation if enabled.
enum class ReferenceForm { Matlab, Tpik };
Vector solveReference(const HierarchyModel& model, const HierarchyData& data,
                      ReferenceForm form = ReferenceForm::Matlab, Matrix* finalQ = nullptr);

// Reference single level (plain formulas, SVD). Allocates. Outputs rho, Q (updated), W, K, T.
struct LevelResult {
  Vector rho;
  Matrix Q, W, K, T;
};
LevelResult levelReference(const Matrix& J, const Vector& a, const Matrix& Q, const Vector& rho,
                           const Vector& xref, const Regularisation& reg, double w);

}  // namespace uvms::icat
