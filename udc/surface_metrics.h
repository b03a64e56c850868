// Surface fidelity beyond distance: normal consistency and F-score between two triangle meshes, from
// the same area-weighted samples and exact closest points as chamfer_point_to_surface (udc/surface_distance.h),
// and the mesh-quality counts of one mesh (manifoldness, boundary, components, orientation).
//
// Definitions (a = reference, e.g. the input of a round trip; b = the mesh compared with it):
//  - Samples: n per mesh, area-weighted, a with Rng(seed), b with Rng(seed + 1) (the Chamfer samples).
//  - Normal consistency: for a sample on face f of one mesh and the closest face g of the other mesh,
//    |cos| between the unit normals of f and g (oriented: the signed cos). nc_ab is the mean over the
//    samples of a, nc_ba over those of b, nc() their average. Where the closest point lies on a face of
//    zero area (no normal; in practice on the edge of a real face), the closest face with a normal
//    gives it, as NDC's nearest sample would (zero-area faces get no samples); only a mesh without any
//    face of non-zero area leaves samples out of the mean (counted in `skipped`). The distances
//    (Chamfer, F) are to the whole surface.
//  - F-score at threshold t: recall = share of a's samples within distance < t of b, precision = share of
//    b's samples within < t of a, F = 2PR / (P + R) (0 when both are 0).
//  - Where the NC deficit lies (NcBreakdown): each direction's samples binned by the distance to their
//    closest face (cut at the F thresholds) and by |cos| (cut at kNcCosEdges); loss of a bin = its
//    sum of (1 - |cos|) / (2 n_kept), so the bins of both directions add up to 1 - nc().
#pragma once
#include <cstdint>
#include <vector>

#include "edge_metrics.h"
#include "mesh.h"
#include "surface_distance.h"

namespace genudc {

struct FScore {
  double threshold = 0;  // in the meshes' units
  double precision = 0, recall = 0;
  double f() const { return precision + recall > 0 ? 2 * precision * recall / (precision + recall) : 0.0; }
};

// |cos| bin edges of the NC breakdown: rims / risers / tilted / parallel (< 0.5, 0.5-0.9, 0.9-0.97, >= 0.97).
inline constexpr double kNcCosEdges[3] = {0.5, 0.9, 0.97};
inline constexpr int kNcCosBins = 4;

// One direction's samples by distance bin d (distance < thresholds[0], [0]..[1], ..., >= the last:
// thresholds.size() + 1 bins) and |cos| bin c; index d * kNcCosBins + c. Skipped samples count in
// `share` (by distance, cos bin 0) but not in `loss`.
struct NcBreakdown {
  int distance_bins = 0;
  std::vector<double> share;  // fraction of this direction's samples in the bin
  std::vector<double> loss;   // the bin's share of 1 - nc(): sum (1 - |cos|) / (2 n_kept)
  double share_at(int d, int c) const { return share[size_t(d * kNcCosBins + c)]; }
  double loss_at(int d, int c) const { return loss[size_t(d * kNcCosBins + c)]; }
  // Summed over distance bins >= d (every |cos| bin).
  double share_from(int d) const { return sum_from(share, d); }
  double loss_from(int d) const { return sum_from(loss, d); }

 private:
  static double sum_from(const std::vector<double>& v, int d) {
    double s = 0;
    for (size_t i = size_t(d * kNcCosBins); i < v.size(); ++i) s += v[i];
    return s;
  }
};

struct SurfaceComparison {
  ChamferResult chamfer;
  double nc_ab = 0, nc_ba = 0;                    // unoriented (mean |cos|)
  double nc_oriented_ab = 0, nc_oriented_ba = 0;  // oriented (mean cos)
  int64_t skipped = 0;                            // samples left out of the normal means (both directions)
  std::vector<FScore> fscore;                     // one per threshold asked for
  EdgeComparison edges;                           // sharp features (udc/edge_metrics.h), when asked for
  NcBreakdown nc_ab_bins, nc_ba_bins;             // where 1 - nc() lies (a's samples, b's samples)
  double nc() const { return 0.5 * (nc_ab + nc_ba); }
  double nc_oriented() const { return 0.5 * (nc_oriented_ab + nc_oriented_ba); }
};

// Chamfer (bit-identical to chamfer_point_to_surface(a, b, n, seed)), normal consistency and F-scores
// at `thresholds`; with edge_unit > 0 also the sharp-edge metrics of the same samples, lengths in
// edge_unit (NDC: the reference's bounding-box diagonal). Parallel over points (OpenMP, static
// schedule, deterministic).
SurfaceComparison compare_surfaces(const TriMesh& a, const TriMesh& b, int n, uint64_t seed,
                                   const std::vector<double>& thresholds, double edge_unit = 0);

// Topology of a triangle mesh by vertex index (positions are not compared; faces with a repeated
// vertex index are ignored).
struct MeshQuality {
  int64_t edges = 0;                // undirected edges
  int64_t boundary_edges = 0;       // used by exactly one face
  int64_t non_manifold_edges = 0;   // used by three faces or more
  int64_t non_manifold_vertices = 0;  // faces around the vertex form more than one fan (edge-connected
                                      // through edges at the vertex): e.g. two cones touching at a tip
  int64_t components = 0;           // of faces, connected through shared vertices
  int64_t inconsistent_edges = 0;   // edges of two faces that traverse them in the same direction
  bool consistently_oriented() const { return inconsistent_edges == 0; }
  bool manifold() const { return non_manifold_edges == 0 && non_manifold_vertices == 0; }
};

MeshQuality mesh_quality(const TriMesh& mesh);

}  // namespace genudc
