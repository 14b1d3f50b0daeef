// The tests' main: GoogleTest's, with a temporary folder of this process's
// own. Every test writes its files under ::testing::TempDir(), which reads
// TEST_TMPDIR at each call: it is set here to a fresh folder (mkdtemp, under
// TEST_TMPDIR or TMPDIR if either is set, else /tmp) and the folder is removed
// when the tests end. So two test runs on one machine (two ctest loops, a
// release and a sanitizer tree, two checkouts) never see each other's files,
// whatever names the tests give them, and a run leaves nothing behind.
#include <stdlib.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

int main(int argc, char** argv) {
  ::testing::InitGoogleMock(&argc, argv);
  std::string parent = "/tmp";
  for (const char* var : {"TEST_TMPDIR", "TMPDIR"})
    if (const char* v = std::getenv(var); v != nullptr && *v != '\0') {
      parent = v;
      break;
    }
  std::string dir = parent + "/keepout-test-XXXXXX";
  if (::mkdtemp(dir.data()) == nullptr) {
    std::fprintf(stderr, "keepout tests: cannot make a temporary folder %s: %s\n", dir.c_str(), std::strerror(errno));
    return 1;
  }
  ::setenv("TEST_TMPDIR", (dir + "/").c_str(), 1);
  const int status = RUN_ALL_TESTS();
  std::error_code ec;
  std::filesystem::remove_all(dir, ec);
  return status;
}
