// UNDC post-processing of the edge flags (as NDC modelpc.py::postprocessing).
//
// A grid face (the square shared by two face-adjacent cubes) has 4 grid edges; its count is how many
// of them are flagged. A quad (flagged edge) has 4 sides, one per grid face containing its edge; a
// side is open when that face's count is 1 (no other quad continues there). open(e) = number of open
// sides of edge e.
//   Pass A (2 times): remove every quad with open >= 3 (dangling flaps, isolated quads).
//   Pass B (once):    add every unflagged inner edge with open >= 2, recompute, drop every quad that
//                     now has open >= 2, and OR with the flags before the pass (nothing original is
//                     removed): only candidates that close a small hole or pit survive.
#pragma once
#include <cstdint>
#include <vector>

#include "udc_grid.h"

namespace genudc {

struct PostprocessStats {
  int64_t removed = 0;  // quads removed by pass A
  int64_t added = 0;    // quads added by pass B
};

// Rewrites grid.F in place.
PostprocessStats postprocess_flags(UdcGrid& grid);

}  // namespace genudc
