// learn: the agents and the learning algorithms behind them, whole. Its parts:
// features.h (the tile-coded feature map), learner.h (the learners and their
// settings), agents.h (every agent, teams, names), checkpoint.h (a learner
// as bytes) and deep.h (a network keepout.deep trained, played without
// PyTorch). Knows nothing of drawing or files.
#pragma once

#include "keepout/agents.h"
#include "keepout/checkpoint.h"
#include "keepout/deep.h"
#include "keepout/features.h"
#include "keepout/learner.h"
