// .udc files: safetensors (tensor/safetensors.h) holding
//   F  U8  (3, X, X, X)   edge flags in {0, 1}, zero on non-inner (padding) edges
//   V  F32 (3, X, X, X)   cube vertices in [0, 1]
// and string metadata: "genudc_udc" = format version ("1"), "resolution" = X, "transform_scale",
// "transform_offset" ("x y z"; grid = input * scale + offset, 17 significant digits), "source" (the
// mesh file name). Python: safetensors.numpy.load_file("a.udc") gives F and V.
//
// The loader checks the container (safetensors.h) and then the content: version, resolution against
// the shapes, dtypes, F in {0, 1} with zero padding, V finite in [0, 1], a finite positive scale.
// Every problem is a FileError "<path>: <problem>".
#pragma once
#include <string>

#include "tensor/safetensors.h"
#include "udc_grid.h"

namespace genudc {

constexpr const char* kUdcFormatKey = "genudc_udc";
constexpr const char* kUdcFormatVersion = "1";

void save_udc(const std::string& path, const UdcGrid& grid);  // atomic
UdcGrid load_udc(const std::string& path);

SafeTensors udc_to_safetensors(const UdcGrid& grid);
UdcGrid udc_from_safetensors(const SafeTensors& st);  // errors name st.source
// True when `st` carries the .udc metadata key (for commands that dispatch on content).
bool is_udc(const SafeTensors& st);

}  // namespace genudc
