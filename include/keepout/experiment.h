// experiment: the module whole, for the front ends. Its parts: config.h (the
// config file and its keys), runner.h (plans, runs, the thread pool,
// summaries), store.h (the results database), match.h (a match's agents,
// checkpoints on disk, Match, the oracle), stats.h, files.h and replay.h.
#pragma once

#include "keepout/config.h"
#include "keepout/files.h"
#include "keepout/match.h"
#include "keepout/replay.h"
#include "keepout/runner.h"
#include "keepout/stats.h"
#include "keepout/store.h"
