// Two-run scheme (algorithm.md section 7): FIRST_RUN over qdot with xdot as a parameter, SECOND_RUN
// over xdot, composition. Built on levelOperators() (same K, T, Q as the one-run solver).
#include "uvms/icat/two_run.hpp"

#include <Eigen/LU>
#include <stdexcept>

namespace uvms::icat {

struct TwoRunData::Workspace {
  Workspace(int nq, int maxRows) : wq(nq, maxRows), wx(6, maxRows), wqDamp(nq, nq), wxDamp(6, 6) {}
  LevelWorkspace wq, wx;          // first run (nq), second run (6)
  LevelWorkspace wqDamp, wxDamp;  // damping levels (rows = nq / 6)
  Matrix Jq, Jx, Jt, MP, Qq, Qx, Iq, Ix, tmpP;
  Vector aEff, r, onesQ, onesX, tmpq, tmpx;
};

void TwoRunData::WorkspaceDeleter::operator()(Workspace* w) const noexcept {
  delete w;
}

TwoRunModel::TwoRunModel(const HierarchyModel& hierarchy, const std::string& toolLevel)
    : dof_(hierarchy.dof()) {
  if (dof_ <= 6)
    throw std::invalid_argument("two-run: hierarchy dof must exceed 6 (got " + std::to_string(dof_) + ")");
  if (!toolLevel.empty()) {
    toolLevel_ = hierarchy.levelIndex(toolLevel);
    if (toolLevel_ < 0) throw std::invalid_argument("two-run: unknown tool level '" + toolLevel + "'");
  }
}

TwoRunData::TwoRunData(const TwoRunModel& model, const HierarchyModel& hierarchy)
    : ws(new Workspace(model.nq(), hierarchy.maxRows())) {
  if (hierarchy.dof() != model.dof()) throw std::invalid_argument("two-run: model and hierarchy dof differ");
  const int N = model.dof(), nq = model.nq(), mr = hierarchy.maxRows();
  M.setZero(N, 6);
  Nq.setZero(N, nq);
  rho.setZero(nq);
  P.setZero(nq, 6);
  xdot.setZero(6);
  Qs.setIdentity(6, 6);
  qdot.setZero(nq);
  ydot.setZero(N);
  auto& w = *ws;
  w.Jq.setZero(mr, nq);
  w.Jx.setZero(mr, 6);
  w.Jt.setZero(mr, 6);
  w.MP.setZero(N, 6);
  w.Qq.setIdentity(nq, nq);
  w.Qx.setIdentity(6, 6);
  w.Iq.setIdentity(nq, nq);
  w.Ix.setIdentity(6, 6);
  w.tmpP.setZero(std::max(mr, nq), 6);
  w.aEff.setZero(mr);
  w.r.setZero(std::max(mr, nq));
  w.onesQ.setOnes(nq);
  w.onesX.setOnes(6);
  w.tmpq.setZero(nq);
  w.tmpx.setZero(6);
}

Status changeOfVariables(ConstMatrixRef J, const Matrix6& S, MatrixRef M, MatrixRef Nq) noexcept {
  const Eigen::Index nq = J.cols();
  const Eigen::Index N = nq + 6;
  if (J.rows() != 6 || M.rows() != N || M.cols() != 6 || Nq.rows() != N || Nq.cols() != nq)
    return Status::SizeMismatch;
  if (!J.allFinite() || !S.allFinite()) {
    M.setZero();
    Nq.setZero();
    return Status::NonFiniteInput;
  }
  Eigen::FullPivLU<Matrix6> lu(S);
  if (!lu.isInvertible()) {
    M.setZero();
    Nq.setZero();
    return Status::InvalidArgument;
  }
  const Matrix6 Si = lu.inverse();
  M.topRows(nq).setZero();
  M.bottomRows(6) = Si;
  Nq.topRows(nq).setIdentity();
  Nq.bottomRows(6).noalias() = -Si * J;
  return Status::Ok;
}

namespace {

Status checkInputs(const TwoRunModel& model, const HierarchyModel& h, const HierarchyData& levels,
                   const TwoRunData& d) noexcept {
  const int N = model.dof();
  if (!d.ws || h.dof() != N || d.M.rows() != N || d.M.cols() != 6 || d.Nq.rows() != N ||
      d.Nq.cols() != model.nq() || static_cast<int>(levels.level.size()) != h.numLevels() ||
      levels.transition.size() != h.numLevels() || d.ws->aEff.size() < h.maxRows())
    return Status::SizeMismatch;
  bool finiteOk = d.M.allFinite() && d.Nq.allFinite() && levels.transition.allFinite();
  for (int k = 0; k < h.numLevels(); ++k) {
    const LevelInput& l = levels.level[static_cast<std::size_t>(k)];
    const int m = h.rows(k);
    if (l.J.rows() != m || l.J.cols() != N || l.a.size() != m || l.xref.size() != m)
      return Status::SizeMismatch;
    finiteOk = finiteOk && l.J.allFinite() && l.a.allFinite() && l.xref.allFinite();
  }
  if (!finiteOk) return Status::NonFiniteInput;
  if ((levels.transition.array() < 0.0).any() || (levels.transition.array() > 1.0).any())
    return Status::InvalidArgument;
  return Status::Ok;
}

// First run; with xdotNum != nullptr the right-hand side is numeric (xref - Jx xdot) and only rho
// is propagated (result in d.ws->tmpq), otherwise rho and P.
Status firstRunImpl(const TwoRunModel& model, const HierarchyModel& h, const HierarchyData& levels,
                    TwoRunData& d, const ConstVectorRef* xdotNum) noexcept {
  auto& w = *d.ws;
  const int nq = model.nq();
  Vector& rho = xdotNum ? w.tmpq : d.rho;
  rho.setZero();
  if (!xdotNum) d.P.setZero();
  w.Qq.setIdentity();
  for (int k = 0; k < h.numLevels(); ++k) {
    const LevelInput& l = levels.level[static_cast<std::size_t>(k)];
    const int m = h.rows(k);
    w.aEff.head(m) = levels.transition(k) * l.a;
    if ((w.aEff.head(m).array() == 0.0).all()) continue;  // exact no-op
    w.Jq.topRows(m).noalias() = l.J * d.Nq;
    w.Jx.topRows(m).noalias() = l.J * d.M;
    const Status s = levelOperators(w.Jq.topRows(m), w.aEff.head(m), w.Qq, h.level(k).reg, h.w(), w.wq);
    if (s != Status::Ok) return s;
    const auto K = w.wq.K.leftCols(m);
    // rho <- rho + K (rhs - Jq rho), rhs = xref (symbolic part) or xref - Jx xdot (numeric).
    w.r.head(m) = l.xref;
    if (xdotNum) w.r.head(m).noalias() -= w.Jx.topRows(m) * (*xdotNum);
    w.r.head(m).noalias() -= w.Jq.topRows(m) * rho;
    rho.noalias() += K * w.r.head(m);
    if (!xdotNum) {
      // P <- T P - K Jx = P - K (Jq P + Jx).
      w.tmpP.topRows(m) = w.Jx.topRows(m);
      w.tmpP.topRows(m).noalias() += w.Jq.topRows(m) * d.P;
      d.P.noalias() -= K * w.tmpP.topRows(m);
    }
  }
  if (h.hasDampingLevel()) {
    const Status s = levelOperators(w.Iq, w.onesQ, w.Qq, h.damping(), h.w(), w.wqDamp);
    if (s != Status::Ok) return s;
    const auto K = w.wqDamp.K.leftCols(nq);
    w.r.head(nq) = rho;
    rho.noalias() -= K * w.r.head(nq);
    if (!xdotNum) {
      w.tmpP.topRows(nq) = d.P;
      d.P.noalias() -= K * w.tmpP.topRows(nq);
    }
  }
  return Status::Ok;
}

}  // namespace

Status firstRun(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
                TwoRunData& data) noexcept {
  Status s = checkInputs(model, hierarchy, levels, data);
  if (s == Status::Ok) s = firstRunImpl(model, hierarchy, levels, data, nullptr);
  if (s != Status::Ok) {
    data.rho.setZero();
    data.P.setZero();
  }
  return s;
}

Status firstRunNumeric(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
                       TwoRunData& data, ConstVectorRef xdot, VectorRef qdot) noexcept {
  if (xdot.size() != 6 || qdot.size() != model.nq()) return Status::SizeMismatch;
  Status s = checkInputs(model, hierarchy, levels, data);
  if (s == Status::Ok && !xdot.allFinite()) s = Status::NonFiniteInput;
  if (s == Status::Ok) s = firstRunImpl(model, hierarchy, levels, data, &xdot);
  if (s != Status::Ok) {
    qdot.setZero();
    return s;
  }
  qdot = data.ws->tmpq;
  return Status::Ok;
}

Status secondRun(const TwoRunModel& model, const HierarchyModel& h, const HierarchyData& levels,
                 TwoRunData& d) noexcept {
  auto fail = [&](Status s) noexcept {
    d.xdot.setZero();
    d.Qs.setIdentity();
    return s;
  };
  Status s = checkInputs(model, h, levels, d);
  if (s != Status::Ok) return fail(s);
  if (!d.rho.allFinite() || !d.P.allFinite()) return fail(Status::NonFiniteInput);
  auto& w = *d.ws;
  // Jacobians w.r.t. xdot: J~ = J (M + Nq P); references r~ = xref - J Nq rho.
  w.MP = d.M;
  w.MP.noalias() += d.Nq * d.P;
  d.xdot.setZero();
  w.Qx.setIdentity();
  d.Qs.setIdentity();
  for (int k = 0; k < h.numLevels(); ++k) {
    const LevelInput& l = levels.level[static_cast<std::size_t>(k)];
    const int m = h.rows(k);
    if (k == model.toolLevel()) d.Qs = w.Qx;
    w.aEff.head(m) = levels.transition(k) * l.a;
    if ((w.aEff.head(m).array() == 0.0).all()) continue;
    w.Jt.topRows(m).noalias() = l.J * w.MP;
    w.Jq.topRows(m).noalias() = l.J * d.Nq;
    w.r.head(m) = l.xref;
    w.r.head(m).noalias() -= w.Jq.topRows(m) * d.rho;
    w.r.head(m).noalias() -= w.Jt.topRows(m) * d.xdot;
    s = levelOperators(w.Jt.topRows(m), w.aEff.head(m), w.Qx, h.level(k).reg, h.w(), w.wx);
    if (s != Status::Ok) return fail(s);
    d.xdot.noalias() += w.wx.K.leftCols(m) * w.r.head(m);
  }
  if (h.hasDampingLevel()) {
    s = levelOperators(w.Ix, w.onesX, w.Qx, h.damping(), h.w(), w.wxDamp);
    if (s != Status::Ok) return fail(s);
    w.tmpx = d.xdot;
    d.xdot.noalias() -= w.wxDamp.K * w.tmpx;
  }
  if (!d.xdot.allFinite()) return fail(Status::NonFiniteInput);
  return Status::Ok;
}

Status compose(const TwoRunModel& model, TwoRunData& d, ConstVectorRef xdot) noexcept {
  if (xdot.size() != 6 || d.qdot.size() != model.nq() || d.ydot.size() != model.dof())
    return Status::SizeMismatch;
  if (!xdot.allFinite() || !d.rho.allFinite() || !d.P.allFinite() || !d.M.allFinite() || !d.Nq.allFinite()) {
    d.qdot.setZero();
    d.ydot.setZero();
    return Status::NonFiniteInput;
  }
  d.qdot = d.rho;
  d.qdot.noalias() += d.P * xdot;
  d.ydot.noalias() = d.M * xdot;
  d.ydot.noalias() += d.Nq * d.qdot;
  return Status::Ok;
}

Status twoRun(const TwoRunModel& model, const HierarchyModel& hierarchy, const HierarchyData& levels,
              TwoRunData& data) noexcept {
  Status s = firstRun(model, hierarchy, levels, data);
  if (s == Status::Ok) s = secondRun(model, hierarchy, levels, data);
  if (s == Status::Ok) s = compose(model, data, data.xdot);
  if (s != Status::Ok) {
    data.qdot.setZero();
    data.ydot.setZero();
    data.xdot.setZero();
  }
  return s;
}

}  // namespace uvms::icat
