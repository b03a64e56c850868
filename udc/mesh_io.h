// Reading and writing triangle meshes: OBJ, OFF, PLY (ASCII, binary little/big endian), STL (ASCII and
// binary) in; OBJ and PLY out.
//
// The readers parse the files themselves instead of going through OpenMesh's readers: OpenMesh reports
// success after 1 of 240 faces of some OFF files and silently splits non-manifold input (see
// ../shared/DEPENDENCIES.md), and fitting needs the faces exactly as written, including non-manifold,
// duplicate and degenerate ones. Polygons are fan-triangulated (v0, vi, vi+1). STL corners are welded
// by exact position. Every count given by a header is checked against what the file holds.
//
// Every problem is a FileError "<path>: <problem>" (tensor/fileio.h): empty file, no faces, a
// coordinate that is NaN/inf or |x| > 1e15, a face index out of range, truncated data, a bad header.
// Writers go through write_file_atomic (temporary file + rename) and print coordinates in the
// shortest form that reads back to the same double, so a written mesh reads back bit-exactly.
#pragma once
#include <string>
#include <vector>

#include "mesh.h"

namespace genudc {

// Largest coordinate magnitude accepted by the readers.
constexpr double kMaxMeshCoordinate = 1e15;

// Reads a mesh; the format comes from the extension (.obj .off .ply .stl, any case).
TriMesh read_mesh(const std::string& path);
// Parses file contents already in memory; `format` is "obj", "off", "ply" or "stl"; `source` names the
// file in errors.
TriMesh parse_mesh(const std::vector<uint8_t>& bytes, const std::string& format, const std::string& source);

// Writes OBJ (ASCII) or PLY (binary little endian, double positions, int32 indices) by extension.
void write_mesh(const std::string& path, const TriMesh& mesh);
std::string mesh_to_obj(const TriMesh& mesh);
std::vector<uint8_t> mesh_to_ply(const TriMesh& mesh);

// True when the extension of `path` is one read_mesh reads.
bool is_mesh_file(const std::string& path);
// Lower-case extension without the dot ("" when none).
std::string file_extension(const std::string& path);

// Checks a mesh in memory the way the readers check files (throws FileError naming mesh.source):
// at least one face, finite coordinates within kMaxMeshCoordinate, indices in range.
void validate_mesh(const TriMesh& mesh);

}  // namespace genudc
