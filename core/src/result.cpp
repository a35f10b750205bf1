#include "otoc/result.hpp"

namespace otoc {

const char* name(SolveStatus s) {
  switch (s) {
    case SolveStatus::iterations: return "iterations";
    case SolveStatus::tolerance: return "tolerance";
    case SolveStatus::line_search_stalled: return "line_search_stalled";
    case SolveStatus::cancelled: return "cancelled";
    case SolveStatus::breakdown: return "breakdown";
  }
  return "?";
}

}  // namespace otoc
