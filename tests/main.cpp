#define CATCH_CONFIG_RUNNER
#include <catch2/catch.hpp>

#include "support/skip.hpp"

int main(int argc, char* argv[]) {
  const int rc = Catch::Session().run(argc, argv);
  // Catch2 returns the number of failed assertions (at most 255): never let a
  // failure look like a skip (support/skip.hpp).
  return rc == peritherm_test::kSkipReturnCode ? 1 : rc;
}
