// Batch fitting for `genudc fit`: inputs are mesh files or folders (searched recursively), one
// OUTDIR/<input name without extension>.udc per mesh, meshes fitted in parallel (one per thread). A
// bad mesh never stops the batch: it gets a record with its error and the others are still written.
#pragma once
#include <cstdint>
#include <string>
#include <vector>

#include "fit.h"

namespace genudc {

struct FitRecord {
  std::string file, output, error;  // output is "" when the mesh failed
  bool ok = false;
  int64_t faces = 0;          // triangles read
  int64_t flagged_edges = 0;  // F = 1
  int64_t vertices = 0;       // UDC vertices: cubes with a crossing on an edge
  double load_ms = 0, fit_ms = 0;
};

// Mesh files named by `inputs` (folders expanded recursively to their .obj/.off/.ply/.stl files,
// sorted). A missing path is kept, so that it fails with its own error.
std::vector<std::string> collect_mesh_inputs(const std::vector<std::string>& inputs);

// Fits every file at resolution X into out_dir (created if needed). Records are in input order.
// Only files [first, last) are fitted (last = -1: to the end; the other records stay empty), so that
// processes can share a batch (`genudc fit` under MPI); output names are checked over all files.
std::vector<FitRecord> fit_batch(const std::vector<std::string>& files, const std::string& out_dir, int X,
                                 bool show_progress, int64_t first = 0, int64_t last = -1,
                                 const FitOptions& options = {});

// The records as JSON text and back (for gathering them from several processes).
std::string fit_records_to_json(const std::vector<FitRecord>& records);
std::vector<FitRecord> fit_records_from_json(const std::string& text);

// The summary JSON: {"resolution": X, "ok": n, "failed": m, "meshes": [record...]}.
std::string fit_summary_json(const std::vector<FitRecord>& records, int X);

}  // namespace genudc
