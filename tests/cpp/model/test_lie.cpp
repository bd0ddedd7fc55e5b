// algorithm.md section 10 check 3 and the other section 1.4 operators.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "uvms/model/lie.hpp"

namespace {
using namespace uvms;
constexpr double kPi = 3.14159265358979323846;

Vector3 randomUnit(std::mt19937& g) {
  std::normal_distribution<double> n;
  Vector3 v(n(g), n(g), n(g));
  return v.normalized();
}

Matrix3 randomRotation(std::mt19937& g) {
  std::uniform_real_distribution<double> u(0.0, kPi);
  return expSO3(randomUnit(g) * u(g));
}

TEST(Lie, SkewIsCrossProduct) {
  std::mt19937 g(1);
  for (int i = 0; i < 20; ++i) {
    const Vector3 r = randomUnit(g) * 3.0, s = randomUnit(g) * 0.7;
    EXPECT_LE((skew(r) * s - r.cross(s)).norm(), 1e-15);
    EXPECT_LE((skew(r) + skew(r).transpose()).norm(), 0.0);
  }
}

TEST(Lie, PhiInverseAndTransfer) {
  std::mt19937 g(2);
  for (int i = 0; i < 20; ++i) {
    const Vector3 r = randomUnit(g) * 2.0;
    EXPECT_LE((Phi(r) * Phi(-r) - Matrix6::Identity()).norm(), 1e-15);
    Vector6 tw;
    tw << randomUnit(g), randomUnit(g);
    const Vector6 at_p = Phi(r) * tw;
    EXPECT_LE((at_p.head<3>() - (tw.head<3>() + tw.tail<3>().cross(r))).norm(), 1e-15);
    EXPECT_LE((at_p.tail<3>() - tw.tail<3>()).norm(), 0.0);
  }
  const Matrix3 R = expSO3(Vector3(0.1, 0.2, 0.3));
  const Matrix6 r6 = R6(R);
  EXPECT_EQ((r6.topLeftCorner(3, 3) - R).norm(), 0.0);
  EXPECT_EQ((r6.bottomRightCorner(3, 3) - R).norm(), 0.0);
  EXPECT_EQ(r6.topRightCorner(3, 3).norm(), 0.0);
  EXPECT_EQ(r6.bottomLeftCorner(3, 3).norm(), 0.0);
}

TEST(Lie, VersorLemmaOfEqualRotationsIsZero) {
  std::mt19937 g(3);
  for (int i = 0; i < 50; ++i) {
    const Matrix3 R = randomRotation(g);
    EXPECT_LE(versorLemma(R, R).norm(), 1e-15);
  }
}

TEST(Lie, VersorLemmaRecoversRotationVector) {
  std::mt19937 g(4);
  std::uniform_real_distribution<double> u(1e-6, kPi - 1e-6);
  double worst = 0.0;
  for (int i = 0; i < 1000; ++i) {
    const Matrix3 R1 = randomRotation(g);
    const Vector3 k = randomUnit(g);
    const double theta = (i < 5) ? std::vector<double>{1e-9, 1e-4, 0.5, kPi - 1e-4, kPi - 1e-7}[i] : u(g);
    const Matrix3 R2 = expSO3(theta * k) * R1;
    worst = std::max(worst, (versorLemma(R1, R2) - theta * k).norm());
  }
  EXPECT_LE(worst, 1e-12) << "check 3 of algorithm.md section 10";
}

TEST(Lie, VersorLemmaThetaPi) {
  std::mt19937 g(5);
  for (int i = 0; i < 100; ++i) {
    const Matrix3 R1 = randomRotation(g);
    const Vector3 k = randomUnit(g);
    const Matrix3 R2 = expSO3(kPi * k) * R1;
    const Vector3 rho = versorLemma(R1, R2);
    EXPECT_NEAR(rho.norm(), kPi, 1e-7);
    // The axis is +-k, and rotating R1 by rho gives R2.
    EXPECT_NEAR(std::abs(rho.normalized().dot(k)), 1.0, 1e-7);
    EXPECT_LE((expSO3(rho) * R1 - R2).norm(), 1e-6);
  }
  // Exactly pi about coordinate axes (sigma is exactly zero).
  for (int a = 0; a < 3; ++a) {
    const Matrix3 R2 = Eigen::AngleAxisd(kPi, Vector3::Unit(a)).toRotationMatrix();
    const Vector3 rho = versorLemma(Matrix3::Identity(), R2);
    EXPECT_NEAR(rho.norm(), kPi, 1e-12);
    EXPECT_NEAR(std::abs(rho[a]), kPi, 1e-12);
  }
}

TEST(Lie, ReducedVersorLemma) {
  std::mt19937 g(6);
  std::uniform_real_distribution<double> u(1e-6, kPi - 1e-6);
  for (int i = 0; i < 200; ++i) {
    const Vector3 a = randomUnit(g);
    Vector3 k = a.cross(randomUnit(g)).normalized();
    const double th = u(g);
    const Vector3 b = expSO3(th * k) * a;
    EXPECT_LE((reducedVersorLemma(a, b) - th * k).norm(), 1e-10);
    EXPECT_LE(reducedVersorLemma(a, a).norm(), 0.0);
    // Antiparallel: norm pi, axis perpendicular to a, deterministic, and it maps a onto -a.
    const Vector3 r1 = reducedVersorLemma(a, -a), r2 = reducedVersorLemma(a, -a);
    EXPECT_NEAR(r1.norm(), kPi, 1e-12);
    EXPECT_LE(std::abs(r1.dot(a)), 1e-12);
    EXPECT_EQ(r1, r2);
    EXPECT_LE((expSO3(r1) * a + a).norm(), 1e-12);
  }
  for (int c = 0; c < 3; ++c) {
    const Vector3 r = reducedVersorLemma(Vector3::Unit(c), -Vector3::Unit(c));
    EXPECT_NEAR(r.norm(), kPi, 1e-12);
    EXPECT_LE(std::abs(r[c]), 0.0);
  }
}

TEST(Lie, ExpSO3) {
  std::mt19937 g(7);
  for (int i = 0; i < 100; ++i) {
    const Vector3 w = randomUnit(g) * (i < 3 ? std::pow(10.0, -3 - 3 * i) : 0.03 * i);
    const Matrix3 R = expSO3(w);
    const Matrix3 ref = Eigen::AngleAxisd(w.norm(), w.norm() > 0 ? Vector3(w.normalized()) : Vector3::UnitX())
                            .toRotationMatrix();
    EXPECT_LE((R - ref).norm(), 1e-14);
    EXPECT_LE((R * R.transpose() - Matrix3::Identity()).norm(), 1e-14);
    if (w.norm() < kPi) {
      EXPECT_LE((logSO3(R) - w).norm(), 1e-12);
    }
  }
  EXPECT_LE((expSO3(Vector3::Zero()) - Matrix3::Identity()).norm(), 0.0);
}

TEST(Lie, OrthonormalizeProjectsOnSO3) {
  std::mt19937 g(8);
  std::normal_distribution<double> n(0.0, 1e-3);
  for (int i = 0; i < 50; ++i) {
    const Matrix3 R = randomRotation(g);
    Matrix3 P = R;
    for (int k = 0; k < 9; ++k) P.data()[k] += n(g);
    const Matrix3 Q = orthonormalize(P);
    EXPECT_LE((Q * Q.transpose() - Matrix3::Identity()).norm(), 1e-14);
    EXPECT_NEAR(Q.determinant(), 1.0, 1e-14);
    EXPECT_LE((Q - R).norm(), 1e-2);
    EXPECT_LE((orthonormalize(R) - R).norm(), 1e-14);
  }
}

TEST(Lie, ReorthonormalizeMatchesThePolarFactorNearSO3AndFallsBackFarFromIt) {
  std::mt19937 g(9);
  for (double dev : {1e-15, 1e-12, 1e-8, 1e-3, 0.5}) {
    std::normal_distribution<double> n(0.0, dev);
    for (int i = 0; i < 50; ++i) {
      const Matrix3 R = randomRotation(g);
      Matrix3 P = R;
      for (int k = 0; k < 9; ++k) P.data()[k] += n(g);
      const Matrix3 Q = reorthonormalize(P);
      // The nearest rotation (SVD polar factor): within rounding when the Newton step is taken
      // (deviation^2 <= 1e-12 even at the 1e-6 switch), exactly it when the SVD is.
      EXPECT_LE((Q - orthonormalize(P)).norm(), 1e-11) << "deviation " << dev;
      EXPECT_LE((Q * Q.transpose() - Matrix3::Identity()).norm(), 1e-11) << "deviation " << dev;
      EXPECT_NEAR(Q.determinant(), 1.0, 1e-11);
    }
  }
  // A product of many rotations stays on SO(3) to rounding through repeated single steps.
  Matrix3 R = Matrix3::Identity();
  const Matrix3 S = expSO3(Vector3(0.01, -0.02, 0.03));
  for (int k = 0; k < 100000; ++k) R = reorthonormalize(R * S);
  EXPECT_LE((R.transpose() * R - Matrix3::Identity()).cwiseAbs().maxCoeff(), 1e-15);
  EXPECT_LE((reorthonormalize(2.0 * Matrix3::Identity()) - Matrix3::Identity()).norm(), 1e-15);
}

TEST(Lie, SaturationPreservesDirection) {
  Vector6 x;
  x << 1.0, -4.0, 2.0, 0.5, 0.0, -1.0;
  const Vector6 y = saturated(x, 2.0);
  EXPECT_DOUBLE_EQ(y.cwiseAbs().maxCoeff(), 2.0);
  EXPECT_LE((y - x * 0.5).norm(), 1e-15);
  EXPECT_EQ(saturated(x, 10.0), x);  // below the bound: untouched
  Vector v = Vector::LinSpaced(13, -3.0, 3.0);
  const Vector v0 = v;
  saturate(v.segment(2, 5), 1.0);  // works on a segment in place
  EXPECT_DOUBLE_EQ(v.segment(2, 5).cwiseAbs().maxCoeff(), 1.0);
  EXPECT_LE((v.segment(2, 5) - v0.segment(2, 5) * (1.0 / v0.segment(2, 5).cwiseAbs().maxCoeff())).norm(),
            1e-15);
  EXPECT_EQ(v.head(2), v0.head(2));
  Vector3 bad(1.0, std::nan(""), 0.0);
  saturate(bad, 1.0);
  EXPECT_EQ(bad, Vector3::Zero());
  const Vector3 z = saturated(Vector3(1, 2, 3), -1.0);
  EXPECT_EQ(z, Vector3::Zero());
}

TEST(Lie, RpyRoundTripAndCartesianError) {
  std::mt19937 g(9);
  std::uniform_real_distribution<double> u(-3.0, 3.0), p(-1.5, 1.5);
  for (int i = 0; i < 100; ++i) {
    const Vector3 rpy(u(g), p(g), u(g));
    const Matrix3 R = rpyToRotation(rpy.x(), rpy.y(), rpy.z());
    const Vector3 back = rotationToRpy(R);
    EXPECT_LE((rpyToRotation(back.x(), back.y(), back.z()) - R).norm(), 1e-12);
    EXPECT_LE((back - rpy).norm(), 1e-9);
  }
  // roll about x only
  EXPECT_LE((rpyToRotation(0.3, 0, 0) - Eigen::AngleAxisd(0.3, Vector3::UnitX()).toRotationMatrix()).norm(),
            1e-15);
  const Isometry a = makeTransform(Vector3(1, 2, 3), Vector3(0.1, 0.2, 0.3));
  const Isometry b = makeTransform(Vector3(-1, 0, 3), Vector3(0.1, 0.2, 0.3 + 0.5));
  const Vector6 e = cartesianError(a, b);
  EXPECT_LE((e.head<3>() - Vector3(-2, -2, 0)).norm(), 1e-15);
  EXPECT_LE((expSO3(e.tail<3>()) * a.linear() - b.linear()).norm(), 1e-12);
}

}  // namespace
