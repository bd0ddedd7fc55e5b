// A scratch file path that no other test process uses: ctest runs the test cases of one binary as
// parallel processes, so a fixed name under TempDir() lets one case overwrite another's file.
#pragma once
#include <string>

namespace uvms::testing {

// TempDir()/<suite>.<test>.<pid>.<name>
std::string tempPath(const std::string& name);

}  // namespace uvms::testing
