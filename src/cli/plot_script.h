#pragma once
namespace keepout::cli {
extern const char* const kPlotScript;  // scripts/plot.py
}
