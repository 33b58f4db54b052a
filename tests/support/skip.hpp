#pragma once
// A test that cannot run here (no GPU, no ParaView/VTK XDMF reader, no matplotlib)
// reports SKIP to CTest, not Passed: it prints why and exits with kSkipReturnCode,
// which tests/CMakeLists.txt registers as SKIP_RETURN_CODE. tests/main.cpp turns a
// Catch2 result that happens to equal the code (77 failed assertions) into 1, so a
// failure never reads as a skip. Call it before the test has made anything that
// needs cleaning up (it ends the process at once).
#include <cstdio>
#include <cstdlib>
#include <string>

namespace peritherm_test {

constexpr int kSkipReturnCode = 77;

[[noreturn]] inline void skip(const std::string& why) {
  std::printf("SKIPPED: %s\n", why.c_str());
  std::fflush(stdout);
  std::fflush(stderr);
  std::_Exit(kSkipReturnCode);
}

}  // namespace peritherm_test
