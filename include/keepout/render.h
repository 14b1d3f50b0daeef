// render: draws Keepout into an RGBA buffer in software, for the live viewer
// and for headless pictures alike (one drawing code path). Knows the game's
// types but nothing of learning or windows; src/sim does not depend on it.
#pragma once

#include <cstdint>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "keepout/env.h"
#include "keepout/sim.h"

namespace keepout {

struct Rgba {
  std::uint8_t r = 0, g = 0, b = 0, a = 255;
  friend bool operator==(Rgba, Rgba) = default;
};

namespace colors {
constexpr Rgba kField{24, 28, 34};
constexpr Rgba kWall{200, 200, 200};
constexpr Rgba kZone{230, 200, 60};
constexpr Rgba kBall{255, 140, 20};
constexpr Rgba kAttacker{40, 200, 70};   // green, as in the report's Fig. 4
constexpr Rgba kDefender{50, 110, 235};  // blue
constexpr Rgba kChosen{255, 60, 200};    // the chosen action point
constexpr Rgba kText{235, 235, 235};
}  // namespace colors

// an RGBA image, row-major, 4 bytes a pixel
class Canvas {
 public:
  Canvas(int width, int height);
  int width() const { return w_; }
  int height() const { return h_; }
  std::span<const std::uint8_t> pixels() const { return px_; }
  Rgba at(int x, int y) const;

  void clear(Rgba c);
  void blend(int x, int y, Rgba c, double coverage = 1.0);  // alpha-blends c over the pixel
  void fill_rect(int x, int y, int w, int h, Rgba c);
  void fill_circle(double cx, double cy, double r, Rgba c);
  void ring(double cx, double cy, double r, double thickness, Rgba c);
  void line(double x0, double y0, double x1, double y1, double thickness, Rgba c);
  // text with its baseline at y, in a TrueType font (DejaVu Sans Mono) of `px` pixels;
  // returns the width drawn (0 when no font could be loaded)
  int text(int x, int y, std::string_view s, int px, Rgba c);

 private:
  int w_, h_;
  std::vector<std::uint8_t> px_;
};

// how a world maps to pixels, and what is drawn
struct RenderOptions {
  double px_per_mm = 0.25;
  int margin_px = 16;
  int panel_px = 170;  // the text and probability panel under the arena (0: none)
  bool trails = true;
  bool action_lines = true;
};

// the action-probability strip in the panel: its top below the panel's two
// lines of text, each bar's width and full height (a probability of 1)
inline constexpr int kStripTopPx = 40, kStripBarPx = 22, kStripHeightPx = 72;

// one moment of a trial, as drawn
struct Scene {
  struct Robot {
    Role role = Role::kAttacker;
    Vec2 pos, vel;
    int action = -1;
    Vec2 target;                        // the navigation point its action commanded
    std::vector<Vec2> line;             // the action line it chose from (K points)
    std::vector<double> probabilities;  // its policy at the last decision (learners)
    std::string agent;                  // its name, for the panel
    std::vector<Vec2> trail;            // recent positions, oldest first
    int number = 1;                     // in its team, from 1 (drawn on the robot in teams)
    bool impeded = false;               // left play: drawn faded
  };
  SimConfig sim;
  std::vector<Robot> robots;
  int trial = 0;
  double time_s = 0.0;
  std::int64_t attacker_wins = 0;
  std::int64_t defender_wins = 0;
  std::string status;  // a line of text, e.g. the outcome
  std::string help;    // the bottom line of the panel, e.g. the viewer's keys
};

int canvas_width(const SimConfig& sim, const RenderOptions& o);
int canvas_height(const SimConfig& sim, const RenderOptions& o);
// where a point of the arena lands on the canvas (y points up in the arena, down on screen)
Vec2 to_pixels(const SimConfig& sim, const RenderOptions& o, Vec2 mm);
void draw(const Scene& scene, const RenderOptions& o, Canvas& canvas);

// frame `frame` of trial `trial` of a replay, with the last `trail_ticks`
// positions as trails and the running win counts of the trials before it
Scene replay_scene(const struct Replay& replay, std::size_t trial, std::size_t frame, int trail_ticks = 60);

// the scene of a live trial; `agents` give names and, for learners, the action probabilities
Scene trial_scene(const Trial& trial, std::span<Agent* const> agents);
// the scene of an environment; agent i, when given and not null, names robot i
Scene env_scene(const Env& env, std::span<Agent* const> agents = {});

// writes the canvas as a PNG file (libpng), atomically
void write_png(const Canvas& canvas, const std::string& path);

}  // namespace keepout
