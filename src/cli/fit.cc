// keepout fit: what a rig's robots did, measured from robot session logs
// (keepout robot --log), as the game keys that describe it; the statistics
// are the library's (rig_fit.h), this file reads options and prints
#include <algorithm>
#include <cmath>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "cli.h"
#include "keepout/rig_fit.h"

namespace keepout::cli {

namespace {

struct FitArgs {
  std::vector<std::string> logs;
  bool json = false;
};

int run_fit(const FitArgs& a) {
  const RigFit f = fit_rig(read_session_tracks(a.logs));
  auto est = [](const FitEstimate& e) { return nlohmann::ordered_json{{"value", e.value}, {"ci95", {e.lo, e.hi}}}; };
  if (a.json) {
    nlohmann::ordered_json out = {{"logs", a.logs}, {"decision_period_s", f.period}, {"robot_trials", f.robot_tracks}};
    for (Role role : {Role::kAttacker, Role::kDefender}) {
      const RoleFit& r = f.role[static_cast<int>(role)];
      if (r.decisions == 0) continue;
      out[std::string(to_string(role))] = {{"decisions", r.decisions},
                                           {"max_speed_mm_s", est(r.speed)},
                                           {"max_accel_mm_s2", est(r.accel)},
                                           {"lag_s", est(r.lag)}};
      if (std::isfinite(r.turn.value)) out[std::string(to_string(role))]["max_turn_rate_rad_s"] = est(r.turn);
    }
    out["observation"] = {{"velocity_noise_mm_s", est(f.velocity_noise)},
                          {"velocity_lag_s", est(f.velocity_lag)},
                          {"velocity_noise_beside_lag_mm_s", est(f.velocity_rest)}};
    fmt::print("{}\n", out.dump(-1, ' ', false, nlohmann::ordered_json::error_handler_t::replace));
    return 0;
  }
  fmt::print("# keepout fit: {} robot-trials from {} log(s), decisions every {:.3f} s\n", f.robot_tracks,
             a.logs.size(), f.period);
  fmt::print("# the game keys this rig played, as measured; [95% interval] from {} resamples of the trials\n",
             kFitResamples);
  auto line = [](std::string_view key, const FitEstimate& e, int digits, std::string_view what) {
    fmt::print("{} = {:.{}f}{:>{}}# [{:.{}f}, {:.{}f}] {}\n", key, e.value, digits, "",
               std::max<int>(1, 28 - static_cast<int>(key.size()) - 8), e.lo, digits, e.hi, digits, what);
  };
  for (Role role : {Role::kAttacker, Role::kDefender}) {
    const RoleFit& r = f.role[static_cast<int>(role)];
    if (r.decisions == 0) continue;
    fmt::print("\n[{}]  # {} decision periods in play\n", to_string(role), r.decisions);
    line("max_speed_mm_s", r.speed, 0, "the 99th percentile of the speed over a decision period");
    line("max_accel_mm_s2", r.accel, 0, "... of the acceleration over two periods each side (an upper bound)");
    if (std::isfinite(r.lag.value))
      fmt::print("# its robots were {:.3f} s [{:.3f}, {:.3f}] behind their reference robots (the lag the game's "
                 "timing.latency_s would model)\n", r.lag.value, r.lag.lo, r.lag.hi);
    if (std::isfinite(r.turn.value))
      fmt::print("# they turned at up to {:.2f} rad/s [{:.2f}, {:.2f}] over a decision period (the 99th "
                 "percentile; a differential-drive car spins at 2 robots.wheel_speed_mm_s / robots.wheel_base_mm)\n",
                 r.turn.value, r.turn.lo, r.turn.hi);
  }
  fmt::print("\n[observation]\n");
  fmt::print("# the tracked velocity's error, {:.0f} mm/s [{:.0f}, {:.0f}] RMS against the positions' central "
             "difference, as a lag behind the robot and the rest:\n", f.velocity_noise.value, f.velocity_noise.lo,
             f.velocity_noise.hi);
  line("velocity_lag_s", f.velocity_lag, 3, "the error as -lag times the acceleration (least squares)");
  line("velocity_noise_mm_s", f.velocity_rest, 0, "RMS of what the lag leaves");
  return 0;
}

}  // namespace

Action add_fit(CLI::App& app) {
  auto* sub = app.add_subcommand("fit", "measure a rig's game from robot session logs (keepout robot --log): each "
                                        "role's top speed and acceleration, its lag and turn rate, the tracks' velocity error");
  auto a = std::make_shared<FitArgs>();
  sub->add_option("logs", a->logs, "JSON-lines logs of keepout robot or keepout transfer (--log)")
      ->required()
      ->check(CLI::ExistingFile);
  sub->add_flag("--json", a->json, "print one JSON object");
  return [sub, a]() {
    if (!sub->parsed()) return -1;
    return run_fit(*a);
  };
}

}  // namespace keepout::cli
