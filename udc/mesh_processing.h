// Post-processing of triangle meshes with OpenMesh (the half-edge library): Laplacian and Taubin
// smoothing and quadric decimation, as users of extracted meshes expect (MeshDiffusion smooths its outputs).
//
// Extracted UDC meshes can be non-manifold (an edge shared by 3+ faces, two fans touching at a
// vertex), which a half-edge structure cannot hold. The conversion adds faces in order; a face
// OpenMesh refuses (its edge or vertex would become non-manifold, or it traverses an edge in the same
// direction as its neighbour) is tried reversed, and if refused again it gets its own copies of its
// three vertices. The vertices of such split-off faces, originals and copies, are locked: smoothing
// and decimation leave them where they are, so the result is welded back without cracks and the
// non-manifold spots stay as they were.
#pragma once
#include <cstdint>

#include "mesh.h"

namespace genudc {

struct MeshProcessStats {
  int64_t split_faces = 0;    // faces OpenMesh could not attach (given their own vertices)
  int64_t flipped_faces = 0;  // faces attached reversed (orientation made consistent)
  int64_t faces_before = 0, faces_after = 0;
};

// Smoothing of the free vertices (boundary and locked vertices stay fixed; faces are unchanged):
//   laplace: OpenMesh's Jacobi Laplace smoother (uniform weights, tangential and normal direction),
//            p += 0.5 (mean of the neighbours - p) per iteration. Shrinks: a closed mesh loses volume.
//   taubin:  Taubin's lambda|mu filter (SIGGRAPH 1995), written here on OpenMesh's half-edge mesh (OpenMesh
//            9 has no Taubin smoother): per iteration the same uniform step with lambda = 0.5, then one
//            with mu = -0.53, which inflates back what the first shrank. Noise goes, size stays.
enum class Smoothing { laplace, taubin };
constexpr double kTaubinLambda = 0.5, kTaubinMu = -0.53;  // pass band 1/lambda + 1/mu = 0.11
MeshProcessStats smooth_mesh(TriMesh& mesh, int iterations, Smoothing method = Smoothing::laplace);
// Quadric error decimation (OpenMesh ModQuadric, with ModNormalFlipping refusing collapses that flip a
// face) down to round(ratio * faces) faces, ratio in (0, 1]. Vertices and faces are rebuilt; faces
// attached reversed come out in OpenMesh's (consistent) orientation.
MeshProcessStats decimate_mesh(TriMesh& mesh, double ratio);
// How many faces the half-edge conversion splits off and flips (0, 0: a manifold, consistently
// orientable mesh as far as the greedy order sees it).
MeshProcessStats halfedge_view(const TriMesh& mesh);

}  // namespace genudc
