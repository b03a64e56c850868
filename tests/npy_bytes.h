// A .npy file's bytes (format 1.0: magic, version, little-endian header length, header padded to 64
// bytes, raw data): the tests and the fuzz seeds craft point-cloud files with it, bad ones included.
#pragma once
#include <string>

namespace genudc::testing {

inline std::string npy_bytes(const std::string& descr, const std::string& shape, const std::string& data) {
  std::string header = "{'descr': '" + descr + "', 'fortran_order': False, 'shape': " + shape + ", }";
  while ((10 + header.size() + 1) % 64 != 0) header += ' ';
  header += '\n';
  std::string out = "\x93NUMPY";
  out += char(1);
  out += char(0);
  out += char(header.size() & 0xFF);
  out += char(header.size() >> 8);
  return out + header + data;
}

}  // namespace genudc::testing
