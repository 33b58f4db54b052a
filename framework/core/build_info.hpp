#pragma once
// Facts about the build that a run summary records (the result says what made it).
namespace peritherm {
// The source commit the library was built from (`git rev-parse --short=12 HEAD`, "-dirty"
// when tracked files differed from it; "unknown" outside a git checkout), refreshed at every
// build by cmake/BuildInfo.cmake.
const char* build_commit();
}  // namespace peritherm
