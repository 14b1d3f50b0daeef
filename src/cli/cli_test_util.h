// helpers of the tests that run the keepout command as a user would
#pragma once

#include <sys/wait.h>
#include <unistd.h>

#include <array>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

namespace keepout_cli_test {

namespace fs = std::filesystem;

struct Result {
  int code = -1;
  std::string out;  // stdout and stderr together
};

// runs a shell command line; out holds its stdout
inline Result run(const std::string& cmd) {
  Result r;
  FILE* p = popen(cmd.c_str(), "r");
  if (p == nullptr) return r;
  std::array<char, 4096> buf;
  while (std::size_t n = std::fread(buf.data(), 1, buf.size(), p)) r.out.append(buf.data(), n);
  const int status = pclose(p);
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return r;
}

// runs keepout; out holds stdout and stderr, or stdout alone
inline Result keepout(const std::string& args, bool with_stderr = true) {
  return run(std::string(KEEPOUT_CLI) + " " + args + (with_stderr ? " 2>&1" : " 2>/dev/null"));
}

inline std::string slurp(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

// per process, so that two test runs at once (release and sanitizer, or two checkouts) never share a file
inline fs::path temp(const std::string& name) {
  return fs::path(::testing::TempDir()) / (std::to_string(getpid()) + "_" + name);
}

// ffmpeg and ffprobe on the PATH (MP4 output; scripts/setup.sh installs them)
inline bool has_ffmpeg() {
  return std::system("command -v ffmpeg >/dev/null 2>&1 && command -v ffprobe >/dev/null 2>&1") == 0;
}

}  // namespace keepout_cli_test
