// What the robot loop's tests share (loop_test.cc, loop_config_test.cc)
#pragma once

#include <unistd.h>

#include <filesystem>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "keepout/robot_loop.h"

namespace keepout::robot::test {

// read_session's ConfigError for robots.toml `file` with these --sets, or "no error"
inline std::string session_error(const std::string& file, const std::vector<std::string>& sets) {
  try {
    (void)read_session(file, sets);
  } catch (const ConfigError& e) {
    return e.what();
  }
  return "no error";
}

// a fresh path of this test process in the test's temporary folder (nothing there yet)
inline std::filesystem::path fresh_temp_path(const std::string& name) {
  auto p = std::filesystem::path(::testing::TempDir()) / (std::to_string(getpid()) + "_" + name);
  std::filesystem::remove_all(p);
  return p;
}

// an attacker with `agent` on a simulated brick against a still defender (no
// brick), through the synthetic camera, for `trials` trials
inline SessionConfig rehearsal(const std::string& agent, int trials) {
  SessionConfig cfg;
  // the game as NXT cars play it
  cfg.game = ConfigBuilder().file(std::string(KEEPOUT_SOURCE_DIR) + "/configs/nxt.toml").build();
  cfg.robots = {{Role::kAttacker, 10, "sim", agent}, {Role::kDefender, 11, "none", "random"}};
  cfg.camera.width_px = 800;
  cfg.camera.height_px = 660;
  cfg.bricks.pace = Millis{1};
  cfg.trials = trials;
  cfg.max_speed_mm_s = 400;
  return cfg;
}

}  // namespace keepout::robot::test
