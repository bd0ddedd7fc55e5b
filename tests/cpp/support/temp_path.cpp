#include "support/temp_path.hpp"

#include <gtest/gtest.h>
#include <unistd.h>

namespace uvms::testing {

std::string tempPath(const std::string& name) {
  std::string tag = "uvms";
  if (const ::testing::TestInfo* t = ::testing::UnitTest::GetInstance()->current_test_info())
    tag = std::string(t->test_suite_name()) + "." + t->name();
  for (char& ch : tag)
    if (ch == '/') ch = '_';  // parameterised names
  std::string dir = ::testing::TempDir();
  if (!dir.empty() && dir.back() != '/') dir += '/';
  return dir + tag + "." + std::to_string(::getpid()) + "." + name;
}

}  // namespace uvms::testing
