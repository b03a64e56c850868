// Shared by the libFuzzer targets (tests/fuzz, `make fuzz`, docs/robustness.md): the loaders must
// either return or throw std::exception for any bytes — a crash, a sanitizer report, a hang
// (-timeout) or an allocation beyond -malloc_limit_mb is a bug. Every target feeds the bytes to the
// loader's in-memory entry (the one its path version calls after reading the file): no file per input.
#pragma once
#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>
