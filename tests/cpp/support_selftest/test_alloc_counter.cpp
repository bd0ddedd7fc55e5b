// The allocation counter must see every kind of allocation, or the "no allocation in the cycle"
// tests built on it prove nothing.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <memory>
#include <string>
#include <vector>

#include "support/alloc_counter.hpp"

using uvms::testing::AllocationCounter;

TEST(AllocationCounter, SeesOperatorNew) {
  AllocationCounter c;
  auto p = std::make_unique<double[]>(100);
  EXPECT_GE(c.count(), 1u);
}

TEST(AllocationCounter, SeesEigenDynamicMatrices) {
  AllocationCounter c;
  Eigen::MatrixXd m(13, 13);
  m.setZero();
  EXPECT_GE(c.count(), 1u);
}

TEST(AllocationCounter, SeesStdContainers) {
  AllocationCounter c;
  std::vector<int> v(1000, 1);
  std::string s(200, 'x');
  EXPECT_GE(c.count(), 2u);
}

TEST(AllocationCounter, QuietWithoutAllocation) {
  Eigen::MatrixXd a = Eigen::MatrixXd::Random(6, 6), b(6, 6);
  AllocationCounter c;
  b.noalias() = a * a;
  EXPECT_EQ(c.count(), 0u);
}
