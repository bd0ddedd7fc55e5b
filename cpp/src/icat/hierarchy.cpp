// HierarchyModel / HierarchyData / solve (algorithm.md 2.3-2.5), general-Q levelOperators, and the
// plain-formula references used by the tests and benchmarks.
#include "uvms/icat/hierarchy.hpp"

#include <algorithm>
#include <cmath>
#include <set>
#include <stdexcept>

#include "detail.hpp"
#include "small_gemm.hpp"
#include "uvms/core/finite.hpp"
#include "uvms/icat/pinv_reg.hpp"

namespace uvms::icat {

using detail::kMaxDim;
using detail::SMat;
using detail::SVec;

namespace {

void checkReg(const Regularisation& r, const std::string& where) {
  if (!std::isfinite(r.lambda) || r.lambda < 0.0)
    throw std::invalid_argument(where + ": lambda must be finite and >= 0 (got " + std::to_string(r.lambda) +
                                ")");
  if (!std::isfinite(r.eta) || r.eta < 0.0)
    throw std::invalid_argument(where + ": eta must be finite and >= 0 (got " + std::to_string(r.eta) + ")");
}

template <typename D>
bool finite(const Eigen::MatrixBase<D>& x) noexcept {
  return x.allFinite();
}

// tpik saturation: scale delta uniformly so that it fits [lo, hi]; returns the factor.
double saturationFactor(const double* delta, const double* hi, const double* lo, int n) noexcept {
  double f = 1.0;
  for (int i = 0; i < n; ++i) {
    double fi = 1.0;
    if (delta[i] > hi[i])
      fi = std::abs(hi[i] / delta[i]);
    else if (delta[i] < lo[i])
      fi = std::abs(lo[i] / delta[i]);
    f = std::min(f, fi);
  }
  return f;
}

}  // namespace

// ---------------------------------------------------------------------------------------------- model

HierarchyModel::HierarchyModel(HierarchySpec spec) : spec_(std::move(spec)) {
  if (spec_.dof <= 0 || spec_.dof > kMaxDim)
    throw std::invalid_argument("hierarchy: dof must be in [1, " + std::to_string(kMaxDim) + "] (got " +
                                std::to_string(spec_.dof) + ")");
  if (!std::isfinite(spec_.w) || spec_.w < 0.0)
    throw std::invalid_argument("hierarchy: w must be finite and >= 0 (got " + std::to_string(spec_.w) + ")");
  checkReg(spec_.damping, "hierarchy damping level");
  std::set<std::string> names;
  for (std::size_t k = 0; k < spec_.levels.size(); ++k) {
    const LevelSpec& l = spec_.levels[k];
    const std::string where = "hierarchy level " + std::to_string(k) + " '" + l.name + "'";
    if (l.name.empty()) throw std::invalid_argument("hierarchy level " + std::to_string(k) + ": empty name");
    if (!names.insert(l.name).second) throw std::invalid_argument(where + ": duplicate level name");
    if (l.rows <= 0 || l.rows > kMaxDim)
      throw std::invalid_argument(where + ": rows must be in [1, " + std::to_string(kMaxDim) + "] (got " +
                                  std::to_string(l.rows) + ")");
    checkReg(l.reg, where);
    maxRows_ = std::max(maxRows_, l.rows);
    totalRows_ += l.rows;
  }
  const SaturationSpec& s = spec_.saturation;
  if (s.enabled) {
    if (s.upper.size() != spec_.dof || s.lower.size() != spec_.dof)
      throw std::invalid_argument(
          "hierarchy saturation: upper and lower need dof = " + std::to_string(spec_.dof) + " entries");
    if (!s.upper.allFinite() || !s.lower.allFinite() || (s.upper.array() < 0.0).any() ||
        (s.lower.array() > 0.0).any())
      throw std::invalid_argument("hierarchy saturation: need finite upper >= 0 >= lower");
  }
}

int HierarchyModel::levelIndex(const std::string& name) const noexcept {
  for (std::size_t k = 0; k < spec_.levels.size(); ++k)
    if (spec_.levels[k].name == name) return static_cast<int>(k);
  return -1;
}

// ------------------------------------------------------------------------------------- level workspace

struct LevelWorkspace::Impl {
  detail::LevelCore core;
  SMat Q;
  SMat Gfull;
};

void LevelWorkspace::ImplDeleter::operator()(Impl* p) const noexcept {
  delete p;
}

LevelWorkspace::LevelWorkspace(int dof, int maxRows) : impl(new Impl), dof_(dof), maxRows_(maxRows) {
  if (dof <= 0 || dof > kMaxDim || maxRows <= 0 || maxRows > kMaxDim)
    throw std::invalid_argument("LevelWorkspace: dof and maxRows must be in [1, " + std::to_string(kMaxDim) +
                                "]");
  W.setZero(maxRows, maxRows);
  K.setZero(dof, maxRows);
  X2.setZero(dof, maxRows);
}

Status levelOperators(ConstMatrixRef J, ConstVectorRef a, MatrixRef Q, const Regularisation& reg, double w,
                      LevelWorkspace& ws) noexcept {
  const Eigen::Index N = ws.dof();
  const Eigen::Index m = J.rows();
  if (J.cols() != N || a.size() != m || Q.rows() != N || Q.cols() != N || m > ws.maxRows() || m == 0)
    return Status::SizeMismatch;
  if (!finite(J) || !finite(a) || !finite(Q) || !std::isfinite(w) || !std::isfinite(reg.lambda) ||
      !std::isfinite(reg.eta))
    return Status::NonFiniteInput;
  if ((a.array() < 0.0).any() || (a.array() > 1.0).any() || w < 0.0 || reg.lambda < 0.0 || reg.eta < 0.0)
    return Status::InvalidArgument;
  ws.W.topLeftCorner(m, m).setZero();
  ws.K.leftCols(m).setZero();
  ws.X2.leftCols(m).setZero();
  auto& c = ws.impl->core;
  detail::gatherActive(J, a, 1.0, nullptr, c);
  if (c.m == 0) return Status::Ok;  // exact no-op
  auto& Qs = ws.impl->Q;
  Qs = Q;
  const bool qIsIdentity = Qs.isIdentity(0.0);
  detail::computeLevel(Qs, qIsIdentity, nullptr, reg, w, c);
  // Scatter to the full-row outputs: W = G X1 (m x m, columns of inactive rows are zero).
  auto& G = ws.impl->Gfull;
  G.resize(m, N);
  G.noalias() = J * Qs;
  for (int j = 0; j < c.m; ++j) {
    const int i = c.idx[j];
    ws.X2.col(i) = c.X2.col(j);
    ws.K.col(i) = c.Kc.col(j);
    ws.W.col(i).head(m).noalias() = G * c.X1.col(j);
  }
  // Q <- Q (I - X2 G) = Q - (Q X2) G.
  Q.noalias() -= c.QX2 * c.Gc;
  return Status::Ok;
}

// ----------------------------------------------------------------------------------------------- data

struct HierarchyData::Workspace {
  detail::LevelCore core;
  detail::Factors factors;
  SMat Q;
  SVec rho;
  SVec delta;
  SVec r;
  SVec hi, lo;  // saturation budget
};

void HierarchyData::WorkspaceDeleter::operator()(Workspace* w) const noexcept {
  delete w;
}

HierarchyData::HierarchyData(const HierarchyModel& model) : ws(new Workspace) {
  const int N = model.dof();
  level.resize(static_cast<std::size_t>(model.numLevels()));
  for (int k = 0; k < model.numLevels(); ++k) {
    auto& l = level[static_cast<std::size_t>(k)];
    l.J.setZero(model.rows(k), N);
    l.a.setZero(model.rows(k));
    l.xref.setZero(model.rows(k));
  }
  transition.setOnes(model.numLevels());
  ydot.setZero(N);
  rhoAfterLevel.setZero(N, model.numLevels());
  ws->factors.U.setZero(N, N);
  ws->factors.V.setZero(N, N);
  ws->Q.setIdentity(N, N);
  ws->rho.setZero(N);
  ws->delta.setZero(N);
  ws->hi.setZero(N);
  ws->lo.setZero(N);
}

HierarchyData::HierarchyData(const HierarchyData& o)
    : level(o.level),
      transition(o.transition),
      ydot(o.ydot),
      rhoAfterLevel(o.rhoAfterLevel),
      levelsProcessed(o.levelsProcessed),
      ws(o.ws ? new Workspace(*o.ws) : nullptr) {}

HierarchyData& HierarchyData::operator=(const HierarchyData& o) {
  if (this != &o) {
    HierarchyData tmp(o);
    *this = std::move(tmp);
  }
  return *this;
}

// ---------------------------------------------------------------------------------------------- solve

Status solve(const HierarchyModel& model, HierarchyData& data) noexcept {
  const int N = model.dof();
  const int K = model.numLevels();
  auto fail = [&](Status s) noexcept {
    data.ydot.setZero();
    data.levelsProcessed = 0;
    return s;
  };
  if (!data.ws || data.ydot.size() != N || data.transition.size() != K ||
      static_cast<int>(data.level.size()) != K || data.rhoAfterLevel.rows() != N ||
      data.rhoAfterLevel.cols() != K)
    return fail(Status::SizeMismatch);
  // Validate every input before touching anything (uvms::allFinite: one branch-free pass per array).
  bool sizesOk = true, finiteOk = allFinite(data.transition), rangeOk = true;
  for (int k = 0; k < K; ++k) {
    const LevelInput& l = data.level[static_cast<std::size_t>(k)];
    const int m = model.rows(k);
    if (l.J.rows() != m || l.J.cols() != N || l.a.size() != m || l.xref.size() != m) {
      sizesOk = false;
      break;
    }
    finiteOk = finiteOk && allFinite(l.J) && allFinite(l.a) && allFinite(l.xref);
    for (int i = 0; i < m; ++i) rangeOk = rangeOk && l.a(i) >= 0.0 && l.a(i) <= 1.0;
  }
  if (!sizesOk) return fail(Status::SizeMismatch);
  if (!finiteOk) return fail(Status::NonFiniteInput);
  if (!rangeOk || (data.transition.array() < 0.0).any() || (data.transition.array() > 1.0).any())
    return fail(Status::InvalidArgument);

  auto& w = *data.ws;
  auto& c = w.core;
  auto& f = w.factors;
  const SaturationSpec& sat = model.saturation();
  w.Q.setIdentity(N, N);
  w.rho.setZero(N);
  f.r = 0;
  f.valid = true;
  bool qIsIdentity = true;
  if (sat.enabled) {
    w.hi = sat.upper;
    w.lo = sat.lower;
  }
  int processed = 0;

  // delta = K (xref - J rho) on the active rows, then optional saturation, rho += delta.
  auto applyIncrement = [&](const Regularisation& reg, const detail::Factors* fac, bool qId,
                            bool needQ) noexcept {
    w.r.resize(c.m);
    if (c.jIsIdentity) {
      w.r = c.xc - w.rho;  // J = I: the same values without the product
    } else if (c.jIsSelection) {
      for (int j = 0; j < c.m; ++j) w.r(j) = c.xc(j) - w.rho(c.sel[j]);  // unit rows: likewise
    } else {
      detail::gemm(c.Jc, w.rho, w.r);
      w.r = c.xc - w.r;
    }
    detail::computeLevelDelta(w.Q, qId, fac, reg, model.w(), c, w.r, needQ, w.delta);
    if (sat.enabled) {
      const double s = saturationFactor(w.delta.data(), w.hi.data(), w.lo.data(), N);
      w.delta *= s;
      for (int i = 0; i < N; ++i) {
        w.hi(i) = std::max(w.hi(i) - w.delta(i), 0.1 * sat.upper(i));
        w.lo(i) = std::min(w.lo(i) - w.delta(i), 0.1 * sat.lower(i));
      }
    }
    w.rho += w.delta;
  };

  for (int k = 0; k < K; ++k) {
    const LevelInput& l = data.level[static_cast<std::size_t>(k)];
    const double aT = data.transition(k);
    detail::gatherActive(l.J, l.a, aT, l.xref.data(), c);
    if (c.m > 0) {
      ++processed;
      applyIncrement(model.level(k).reg, &f, qIsIdentity, true);
      // E_new = E + (Q X2) G: append the factors while r stays below N.
      if (f.valid) {
        if (f.r + c.m < N) {
          f.U.middleCols(f.r, c.m) = c.QX2;
          f.V.middleCols(f.r, c.m) = c.Gc.transpose();
          f.r += c.m;
        } else {
          f.valid = false;
        }
      }
      // Q <- Q - (Q X2) G.
      detail::gemm(c.QX2, c.Gc, w.Q, detail::Accumulate::Subtract);
      qIsIdentity = false;
    }
    data.rhoAfterLevel.col(k) = w.rho;
  }

  if (model.hasDampingLevel() && !qIsIdentity) {
    // Final damping level: J = I, A = I, xref = 0. (With Q = I, rho = 0 and it is a no-op.)
    c.m = N;
    // (c.Jc is not read on the J = I path: formGF and the residual use Q and rho directly.)
    c.ac.setOnes(N);
    c.sa.setOnes(N);
    c.a32.setOnes(N);
    c.xc.setZero(N);
    for (int i = 0; i < N; ++i) c.idx[i] = i;
    c.jIsIdentity = true;
    applyIncrement(model.damping(), nullptr, false, false);
    c.jIsIdentity = false;
    ++processed;
  }
  if (sat.enabled) {
    // Final uniform rescaling against the original bounds (tpik Solver).
    const double s = saturationFactor(w.rho.data(), sat.upper.data(), sat.lower.data(), N);
    w.rho *= s;
  }
  if (!allFinite(w.rho)) return fail(Status::NonFiniteInput);
  data.ydot = w.rho;
  data.levelsProcessed = processed;
  return Status::Ok;
}

// ----------------------------------------------------------------------------------------- references

LevelResult levelReference(const Matrix& J, const Vector& a, const Matrix& Q, const Vector& rho,
                           const Vector& xref, const Regularisation& reg, double w) {
  const Eigen::Index N = Q.rows();
  const Matrix A = a.asDiagonal();
  const Matrix A2 = (a.array() * a.array()).matrix().asDiagonal();
  const Matrix G = J * Q;
  const Matrix B = G.transpose() * A * G;
  const Matrix E = Matrix::Identity(N, N) - Q;
  const Matrix Rc = w * E.transpose() * E;
  const Matrix X1 = pinvReg(B + Rc, reg.lambda, reg.eta) * G.transpose() * A2;
  const Matrix X2 = pinvReg(B, reg.lambda, reg.eta) * G.transpose() * A2;
  LevelResult r;
  r.W = G * X1;
  r.K = Q * X2 * r.W;
  r.T = Matrix::Identity(N, N) - r.K * J;
  r.rho = r.T * rho + r.K * xref;
  r.Q = Q * (Matrix::Identity(N, N) - X2 * G);
  return r;
}

Vector solveReference(const HierarchyModel& model, const HierarchyData& data, ReferenceForm form,
                      Matrix* finalQ) {
  const int N = model.dof();
  Vector rho = Vector::Zero(N);
  Matrix Q = Matrix::Identity(N, N);
  const SaturationSpec& sat = model.saturation();
  const bool useSat = form == ReferenceForm::Tpik && sat.enabled;
  Vector hi = sat.upper, lo = sat.lower;
  auto step = [&](const Matrix& J, const Vector& a, const Vector& xref, const Regularisation& reg) {
    if ((a.array() == 0.0).all()) return;  // exact no-op
    const LevelResult r = levelReference(J, a, Q, rho, xref, reg, model.w());
    if (form == ReferenceForm::Matlab) {
      rho = r.rho;
    } else {
      Vector delta = r.K * (xref - J * rho);
      if (useSat) {
        delta *= saturationFactor(delta.data(), hi.data(), lo.data(), N);
        hi = hi - delta;
        lo = lo - delta;
        hi = hi.cwiseMax(0.1 * sat.upper);
        lo = lo.cwiseMin(0.1 * sat.lower);
      }
      rho += delta;
    }
    Q = r.Q;
  };
  for (int k = 0; k < model.numLevels(); ++k) {
    const LevelInput& l = data.level[static_cast<std::size_t>(k)];
    step(l.J, data.transition(k) * l.a, l.xref, model.level(k).reg);
  }
  if (finalQ) *finalQ = Q;
  if (model.hasDampingLevel())
    step(Matrix::Identity(N, N), Vector::Ones(N), Vector::Zero(N), model.damping());
  if (useSat) rho *= saturationFactor(rho.data(), sat.upper.data(), sat.lower.data(), N);
  return rho;
}

}  // namespace uvms::icat
