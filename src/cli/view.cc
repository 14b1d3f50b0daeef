// keepout view: the live SDL2 viewer, over the same canvas as keepout render
#include <chrono>
#include <cstdlib>
#include <deque>
#include <memory>

#include <fmt/format.h>

#include "cli.h"
#include "keepout/learn.h"
#include "keepout/render.h"

#ifdef KEEPOUT_HAVE_SDL2
#include <SDL2/SDL.h>
#endif

namespace keepout::cli {

namespace {

struct ViewArgs {
  ConfigArgs config;
  std::string replay;
  std::string attacker = "grawolf";
  std::string defender = "random";
  std::uint64_t seed = 1;
  double exit_after = 0.0;
  std::string screenshot;
  std::string speed = "1";
  double scale = 0.3;
};

// what the viewer shows: a live trial or a replay, a tick at a time
class Source {
 public:
  virtual ~Source() = default;
  virtual Scene scene() = 0;
  virtual void tick() = 0;       // one tick; moves on to the next trial at the end of one
  virtual void next_trial() = 0;  // r
  virtual const SimConfig& sim() const = 0;
};

class LiveSource final : public Source {
 public:
  LiveSource(const Config& cfg, const ViewArgs& a)
      : cfg_(cfg), match_(cfg, a.attacker, a.defender, a.seed), trial_(match_.trial) {
    begin();
  }
  Scene scene() override {
    Scene s = trial_scene(trial_, match_.agents);
    s.trial = trials_;
    s.attacker_wins = attacker_wins_;
    s.defender_wins = defender_wins_;
    for (std::size_t i = 0; i < s.robots.size(); ++i) s.robots[i].trail.assign(trails_[i].begin(), trails_[i].end());
    if (trial_.over()) s.status = fmt::format("outcome: {}", to_string(trial_.result().outcome));
    return s;
  }
  void tick() override {
    if (trial_.over()) {
      if (++hold_ > 50) next_trial();  // show the end for half a second of simulated time
      return;
    }
    trial_.advance();
    remember();
    if (trial_.over()) {
      if (trial_.result().outcome == Outcome::kAttackerWins) ++attacker_wins_;
      else ++defender_wins_;
    }
  }
  void next_trial() override {
    if (!trial_.over()) {  // abandoned mid-trial: finish it unseen so learners see a whole trial
      while (trial_.advance()) {
      }
      if (trial_.result().outcome == Outcome::kAttackerWins) ++attacker_wins_;
      else ++defender_wins_;
    }
    ++trials_;
    begin();
  }
  const SimConfig& sim() const override { return cfg_.game.sim; }

 private:
  void begin() {
    trial_.begin(match_.rng);
    hold_ = 0;
    trails_.assign(trial_.world().robots.size(), {});
    remember();
  }
  void remember() {
    for (std::size_t i = 0; i < trails_.size(); ++i) {
      trails_[i].push_back(trial_.world().robots[i].pos);
      if (trails_[i].size() > 60) trails_[i].pop_front();
    }
  }
  Config cfg_;
  Match match_;
  Trial& trial_;
  std::vector<std::deque<Vec2>> trails_;
  int trials_ = 0, hold_ = 0;
  std::int64_t attacker_wins_ = 0, defender_wins_ = 0;
};

class ReplaySource final : public Source {
 public:
  explicit ReplaySource(const std::string& path) : replay_(read_replay(path)) {
    for (const auto& w : replay_.warnings) fmt::print(stderr, "keepout view: warning: {}\n", w);
  }
  Scene scene() override { return replay_scene(replay_, trial_, frame_); }
  void tick() override {
    if (frame_ + 1 < replay_.trials[trial_].frames.size()) ++frame_;
    else if (++hold_ > 50) next_trial();
  }
  void next_trial() override {
    if (trial_ + 1 >= replay_.trials.size()) {  // the end: stay on the last frame
      frame_ = replay_.trials[trial_].frames.size() - 1;
      return;
    }
    ++trial_;
    frame_ = 0;
    hold_ = 0;
  }
  const SimConfig& sim() const override { return replay_.sim; }

 private:
  Replay replay_;
  std::size_t trial_ = 0, frame_ = 0;
  int hold_ = 0;
};

constexpr double kSpeeds[] = {0.1, 0.25, 0.5, 1, 2, 4, 8, 16, 64, 0};  // 0: as fast as it goes

#ifdef KEEPOUT_HAVE_SDL2

int view(const ViewArgs& a) {
  std::unique_ptr<Source> source;
  if (!a.replay.empty()) source = std::make_unique<ReplaySource>(a.replay);
  else source = std::make_unique<LiveSource>(a.config.build(), a);

  int speed = 3;
  if (a.speed == "max") speed = static_cast<int>(std::size(kSpeeds)) - 1;
  else
    for (int i = 0; i < static_cast<int>(std::size(kSpeeds)); ++i)
      if (fmt::format("{}", kSpeeds[i]) == a.speed) speed = i;

  RenderOptions o;
  o.px_per_mm = a.scale;
  Canvas canvas(canvas_width(source->sim(), o), canvas_height(source->sim(), o));
  // with no display SDL falls back to a driver that shows nothing, and the
  // viewer would run on invisibly: that is wanted only when asked for by name
  const auto no_display = [](const std::string& why) {
    return std::runtime_error(fmt::format(
        "view: no display to show it on ({}); run it where there is a screen (or name SDL's driver, "
        "SDL_VIDEODRIVER=kmsdrm on a console), or draw to files: keepout render REPLAY -o out.gif, or "
        "SDL_VIDEODRIVER=offscreen keepout view ... --exit-after SECONDS --screenshot FILE.png",
        why));
  };
  const char* asked = std::getenv("SDL_VIDEODRIVER");
  if (asked == nullptr && std::getenv("DISPLAY") == nullptr && std::getenv("WAYLAND_DISPLAY") == nullptr)
    throw no_display("DISPLAY, WAYLAND_DISPLAY and SDL_VIDEODRIVER are unset");
  if (SDL_Init(SDL_INIT_VIDEO) != 0) throw std::runtime_error(fmt::format("SDL: {}", SDL_GetError()));
  struct Quit { ~Quit() { SDL_Quit(); } } quit;
  const std::string driver = SDL_GetCurrentVideoDriver() ? SDL_GetCurrentVideoDriver() : "";
  if ((driver == "offscreen" || driver == "dummy" || driver == "evdev") && (asked == nullptr || driver != asked))
    throw no_display(fmt::format("SDL found only its '{}' driver", driver));
  SDL_Window* win = SDL_CreateWindow("keepout", SDL_WINDOWPOS_CENTERED, SDL_WINDOWPOS_CENTERED, canvas.width(),
                                     canvas.height(), 0);
  if (win == nullptr) throw std::runtime_error(fmt::format("SDL: cannot open a window: {}", SDL_GetError()));
  SDL_Renderer* ren = SDL_CreateRenderer(win, -1, SDL_RENDERER_PRESENTVSYNC);
  if (ren == nullptr) ren = SDL_CreateRenderer(win, -1, SDL_RENDERER_SOFTWARE);
  if (ren == nullptr) throw std::runtime_error(fmt::format("SDL: no renderer: {}", SDL_GetError()));
  SDL_Texture* tex = SDL_CreateTexture(ren, SDL_PIXELFORMAT_RGBA32, SDL_TEXTUREACCESS_STREAMING, canvas.width(), canvas.height());

  const double tick_s = source->sim().tick_s;
  bool paused = false, running = true;
  double due = 0.0;  // ticks owed to the clock
  int shots = 0;
  const auto start = std::chrono::steady_clock::now();
  auto last = start;
  while (running) {
    for (SDL_Event e; SDL_PollEvent(&e);) {
      if (e.type == SDL_QUIT) running = false;
      if (e.type != SDL_KEYDOWN) continue;
      switch (e.key.keysym.sym) {
        case SDLK_q: case SDLK_ESCAPE: running = false; break;
        case SDLK_SPACE: paused = !paused; break;
        case SDLK_RIGHT: if (paused) source->tick(); break;
        case SDLK_UP: speed = std::min<int>(speed + 1, static_cast<int>(std::size(kSpeeds)) - 1); break;
        case SDLK_DOWN: speed = std::max(speed - 1, 0); break;
        case SDLK_r: source->next_trial(); break;
        case SDLK_s: {
          const std::string path = fmt::format("keepout-{:03}.png", shots++);
          write_png(canvas, path);
          fmt::print("screenshot {}\n", path);
          break;
        }
        default: break;
      }
    }
    const auto now = std::chrono::steady_clock::now();
    const double dt = std::chrono::duration<double>(now - last).count();
    last = now;
    if (!paused) {
      if (kSpeeds[speed] == 0) {  // as fast as it goes: fill most of a frame's time with ticks
        const auto until = now + std::chrono::milliseconds(12);
        while (std::chrono::steady_clock::now() < until) source->tick();
      } else {
        for (due += dt * kSpeeds[speed] / tick_s; due >= 1.0; due -= 1.0) source->tick();
      }
    }
    Scene s = source->scene();
    const std::string speed_text = kSpeeds[speed] == 0 ? "max" : fmt::format("{}x", kSpeeds[speed]);
    s.status = fmt::format("{}{}speed {}", s.status.empty() ? "" : s.status + "   ", paused ? "paused   " : "",
                           speed_text);
    s.help = "space pause   right one tick   up/down faster/slower   r new trial   s screenshot   q quit";
    draw(s, o, canvas);
    SDL_UpdateTexture(tex, nullptr, canvas.pixels().data(), canvas.width() * 4);
    SDL_RenderClear(ren);
    SDL_RenderCopy(ren, tex, nullptr, nullptr);
    SDL_RenderPresent(ren);
    if (a.exit_after > 0 && std::chrono::duration<double>(now - start).count() >= a.exit_after) running = false;
    SDL_Delay(1);
  }
  if (!a.screenshot.empty()) {
    write_png(canvas, a.screenshot);
    fmt::print("screenshot {}\n", a.screenshot);
  }
  SDL_DestroyTexture(tex);
  SDL_DestroyRenderer(ren);
  SDL_DestroyWindow(win);
  return 0;
}

#else

int view(const ViewArgs&) {
  throw std::runtime_error("this keepout was built without SDL2: apt-get install libsdl2-dev and rebuild "
                           "(keepout render draws replays without it)");
}

#endif

}  // namespace

Action add_view(CLI::App& app) {
  auto* sub = app.add_subcommand("view", "watch agents play live (SDL2), or replay a recording");
  auto args = std::make_shared<ViewArgs>();
  args->config.add_to(*sub);
  sub->add_option("replay", args->replay, "a replay to show (from keepout play --record); live play without one");
  complete_with(sub->add_option("--attacker", args->attacker, "live: attacker agent: " + agent_list()), agent_words())->capture_default_str();
  complete_with(sub->add_option("--defender", args->defender, "live: defender agent"), agent_words())->capture_default_str();
  sub->add_option("--seed", args->seed, "live: seed")->capture_default_str();
  sub->add_option("--speed", args->speed, "0.1 .. 64 times real time, or max")->capture_default_str();
  sub->add_option("--scale", args->scale, "pixels per millimetre")->check(CLI::Range(0.05, 2.0))->capture_default_str();
  sub->add_option("--exit-after", args->exit_after, "quit after this many seconds (scripts, tests)");
  sub->add_option("--screenshot", args->screenshot, "save the last frame to this PNG on exit");
  return [sub, args]() { return sub->parsed() ? view(*args) : -1; };
}

}  // namespace keepout::cli
