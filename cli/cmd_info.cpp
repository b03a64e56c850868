// `genudc info FILE`: what a file holds, by content. A safetensors file is a .udc grid when it has
// the .udc metadata key (other kinds, e.g. checkpoints, get their own branch in describe_safetensors);
// otherwise its tensors and metadata are listed. Mesh files (by extension) get counts, bounds and a
// topology report: boundary and non-manifold edges and vertices, components, orientation,
// watertightness (udc/surface_metrics.h mesh_quality) and what OpenMesh's half-edge view of the mesh
// has to split off or reverse (udc/mesh_processing.h).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <memory>
#include <set>

#include "command.h"
#include "nn/checkpoint.h"
#include "nn/unet.h"
#include "nn/vae.h"
#include "tensor/fileio.h"
#include "tensor/json_text.h"
#include "tensor/rng.h"
#include "tensor/safetensors.h"
#include "udc/mesh_io.h"
#include "udc/mesh_processing.h"
#include "udc/surface_metrics.h"
#include "udc/udc_file.h"

namespace genudc {
namespace {

void describe_udc(const std::string& path, const SafeTensors& st) {
  const UdcGrid g = udc_from_safetensors(st);
  int64_t axis[3] = {0, 0, 0}, used = 0;
  const size_t nc = g.cells();
  for (int c = 0; c < 3; ++c)
    for (size_t e = 0; e < nc; ++e) axis[c] += g.F[size_t(c) * nc + e];
  for (size_t e = 0; e < nc; ++e)
    used += (g.V[e] != 0.5f || g.V[nc + e] != 0.5f || g.V[2 * nc + e] != 0.5f);
  std::printf("%s: UDC grid, format version %s\n", printable(path).c_str(), printable(st.meta(kUdcFormatKey)).c_str());
  std::printf("  resolution      %d^3  (F: U8 3x%dx%dx%d, V: F32 3x%dx%dx%d)\n", g.X, g.X, g.X, g.X, g.X, g.X, g.X);
  std::printf("  flagged edges   %lld  (x %lld, y %lld, z %lld)\n", (long long)(axis[0] + axis[1] + axis[2]),
              (long long)axis[0], (long long)axis[1], (long long)axis[2]);
  std::printf("  cubes with V != 0.5   %lld of %zu\n", (long long)used, nc);
  std::printf("  transform       grid = input * %.17g + (%.17g, %.17g, %.17g)\n", g.transform.scale,
              g.transform.offset[0], g.transform.offset[1], g.transform.offset[2]);
  std::printf("  source          %s\n", g.source.empty() ? "(none)" : printable(g.source).c_str());
}

void describe_generic(const std::string& path, const SafeTensors& st) {
  std::printf("%s: safetensors, %zu tensors\n", printable(path).c_str(), st.tensors().size());
  for (const auto& t : st.tensors()) {
    std::string shape;
    for (int64_t d : t.second.shape) shape += (shape.empty() ? "" : "x") + std::to_string(d);
    std::printf("  %-32s %s %s\n", printable(t.first).c_str(), dtype_name(t.second.dtype), shape.c_str());
  }
  for (const auto& m : st.metadata)  // file bytes: escaped (printable), values cut to 80 bytes
    std::printf("  meta %s = %s\n", printable(m.first).c_str(), printable(m.second.substr(0, 80)).c_str());
}

// A genudc checkpoint (run folder .ckpt or model folder .safetensors) is validated before it is
// listed: the model of its config and stage is built and the file loaded into it (every tensor
// present with its shape, no unexpected one, no NaN/inf; optimiser and EMA state when present).
void validate_checkpoint(const std::string& path, const SafeTensors& st) {
  const std::string& stage = nn::metadata_entry(st.metadata, "stage", path);
  nn::ModelConfig cfg;
  try {
    cfg = nn::model_config_from_json(parse_json_bounded(nn::metadata_entry(st.metadata, "config", path)), "config");
    cfg.validate();
  } catch (const FileError&) {
    throw;
  } catch (const std::exception& e) {
    throw FileError(path, std::string("metadata 'config': ") + e.what());
  }
  Rng init(0);
  std::unique_ptr<nn::Module> model;
  if (stage == "vae") model = std::make_unique<nn::Vae>(cfg, init);
  else if (stage == "diffusion") model = nn::make_diffusion_unet(cfg, init);
  else if (stage == "refiner") model = nn::make_refiner(cfg, init);
  else throw FileError(path, "metadata 'stage' is not vae, diffusion or refiner: '" + stage.substr(0, 40) + "'");
  bool optim = false, ema = false;
  for (const auto& t : st.tensors()) {
    optim |= t.first.rfind("optim.", 0) == 0;
    ema |= t.first.rfind("ema.", 0) == 0;
  }
  nn::AdamW adamw(model->named_parameters(), nn::AdamWOptions());
  nn::Ema shadow(*model, 0.5f);
  nn::LoadOptions lo;
  lo.expected_config = nn::model_config_to_string(cfg);
  lo.optimizer = optim ? &adamw : nullptr;
  lo.ema = ema ? &shadow : nullptr;
  nn::load_checkpoint(path, *model, lo);
}

// Dispatch on the content of a safetensors file.
void describe_safetensors(const std::string& path, const SafeTensors& st) {
  if (is_udc(st)) return describe_udc(path, st);
  if (st.metadata.count("format") && st.metadata.at("format").rfind("genudc-checkpoint", 0) == 0)
    validate_checkpoint(path, st);
  describe_generic(path, st);
}

void describe_mesh(const std::string& path) {
  const TriMesh m = read_mesh(path);
  const Box3d b = face_bounds(m);  // of the vertices the faces use, as fitting normalises
  std::vector<char> used(m.vertices.size(), 0);
  for (const Tri& t : m.faces)
    for (int32_t v : t) used[size_t(v)] = 1;
  const size_t unused = size_t(std::count(used.begin(), used.end(), 0));
  std::printf("%s: mesh, %zu vertices (%zu used by no face), %zu triangles\n", printable(path).c_str(),
              m.vertices.size(), unused, m.faces.size());
  std::printf("  bounds  (%g, %g, %g) .. (%g, %g, %g)  (of the faces)\n", b.lo[0], b.lo[1], b.lo[2], b.hi[0],
              b.hi[1], b.hi[2]);
  const MeshQuality q = mesh_quality(m);
  const MeshProcessStats h = halfedge_view(m);
  std::printf("  edges   %lld: %lld boundary, %lld non-manifold (3+ faces); %lld non-manifold vertices\n",
              (long long)q.edges, (long long)q.boundary_edges, (long long)q.non_manifold_edges,
              (long long)q.non_manifold_vertices);
  std::printf("  components %lld; consistently oriented: %s (%lld edges traversed the same way by both faces)\n",
              (long long)q.components, q.consistently_oriented() ? "yes" : "no", (long long)q.inconsistent_edges);
  std::printf("  watertight (closed, manifold, oriented): %s\n",
              q.manifold() && q.boundary_edges == 0 && q.consistently_oriented() && !m.faces.empty() ? "yes" : "no");
  std::printf("  half-edge view (OpenMesh): %lld faces kept apart (non-manifold), %lld attached reversed\n",
              (long long)h.split_faces, (long long)h.flipped_faces);
}

// `--compare B`: are two safetensors files (checkpoints, model weights, .udc grids) the same numbers?
// Tensors are compared by name, dtype, shape and bytes; metadata entries that differ are listed (a
// retrained checkpoint may carry another run's config text beside the same weights). Exit status 1
// when any tensor differs or is missing on one side.
int compare_safetensors(const std::string& a_path, const std::string& b_path) {
  const SafeTensors a = load_safetensors(a_path), b = load_safetensors(b_path);
  int64_t same = 0;
  std::vector<std::string> differ;
  for (const auto& [name, ta] : a.tensors()) {
    const auto it = b.tensors().find(name);
    if (it == b.tensors().end()) {
      differ.push_back(name + " (only in " + a_path + ")");
    } else if (ta.dtype != it->second.dtype || ta.shape != it->second.shape || ta.bytes != it->second.bytes) {
      int64_t elems = 0;  // bytes that differ, for the message
      for (size_t i = 0; i < std::min(ta.bytes.size(), it->second.bytes.size()); ++i) elems += ta.bytes[i] != it->second.bytes[i];
      differ.push_back(name + (ta.shape != it->second.shape ? " (shape)" : " (" + std::to_string(elems) + " of " + std::to_string(ta.bytes.size()) + " bytes)"));
    } else {
      ++same;
    }
  }
  for (const auto& kv : b.tensors())
    if (!a.has(kv.first)) differ.push_back(kv.first + " (only in " + b_path + ")");
  std::printf("%s vs %s: %lld tensors identical, %zu differ\n", printable(a_path).c_str(), printable(b_path).c_str(),
              (long long)same, differ.size());
  for (const std::string& d : differ) std::printf("  differs: %s\n", printable(d).c_str());
  std::set<std::string> keys;
  for (const auto& m : a.metadata) keys.insert(m.first);
  for (const auto& m : b.metadata) keys.insert(m.first);
  for (const std::string& k : keys) {
    const auto ia = a.metadata.find(k), ib = b.metadata.find(k);
    if (ia == a.metadata.end() || ib == b.metadata.end() || ia->second != ib->second)
      std::printf("  metadata differs: %s\n", printable(k).c_str());
  }
  return differ.empty() ? 0 : 1;
}

void run_info(const std::string& path) {
  if (is_mesh_file(path)) return describe_mesh(path);
  describe_safetensors(path, load_safetensors(path));
}

CommandRegistrar reg("info", "Describe a .udc file (or another safetensors file, or a mesh)", [](CLI::App& cmd) {
  auto path = std::make_shared<std::string>();
  auto other = std::make_shared<std::string>();
  cmd.add_option("file", *path, "File to describe")->required();
  cmd.add_option("--compare", *other,
                 "Compare with this safetensors file instead: tensors by bytes, metadata by key (exit 1 if a tensor differs)");
  cmd.callback([path, other] {
    if (other->empty()) return run_info(*path);
    if (const int rc = compare_safetensors(*path, *other)) throw ExitCode{rc};
  });
});

}  // namespace
}  // namespace genudc
