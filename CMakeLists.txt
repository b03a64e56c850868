cmake_minimum_required(VERSION 3.25)
project(genudc VERSION 0.1 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(GENUDC_SANITIZE "Build with AddressSanitizer + UBSan" OFF)
option(GENUDC_FUZZ "Build the libFuzzer targets of tests/fuzz (clang; `make fuzz`)" OFF)

include(third_party/deps.cmake)
include(GNUInstallDirs)

# Portable baseline: any x86-64 with AVX2 + FMA. AVX-512 code lives only in *_avx512.cpp translation
# units (compiled with their own flags) and is chosen at run time (tensor/cpu.h).
set(GENUDC_BASE_FLAGS -mavx2 -mfma -mf16c)
set(GENUDC_AVX512_FLAGS -mavx512f -mavx512dq -mavx512bw -mavx512vl -mavx2 -mfma)
# *_avx512bf16.cpp: the bf16 kernels (vdpbf16ps), run only where has_avx512_bf16() (tensor/cpu.h).
set(GENUDC_AVX512BF16_FLAGS ${GENUDC_AVX512_FLAGS} -mavx512bf16)
add_compile_options(${GENUDC_BASE_FLAGS} -fno-trapping-math -Wall -Wextra -Wno-maybe-uninitialized -Wno-unused-parameter)
if(CMAKE_BUILD_TYPE STREQUAL "Release")
  add_compile_options(-O3)
endif()
if(GENUDC_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  add_compile_definitions(GENUDC_NO_ALLOC_CACHE)
  add_link_options(-fsanitize=address,undefined)
endif()
if(GENUDC_FUZZ)  # -O1: the usual libFuzzer level (quick to compile, sanitizers keep their reach); line tables for reports
  add_compile_options(-O1 -gline-tables-only -fsanitize=fuzzer-no-link,address,undefined -fno-omit-frame-pointer
                      -fno-sanitize-recover=undefined -Wno-unknown-warning-option)
  add_compile_definitions(GENUDC_NO_ALLOC_CACHE)
  add_link_options(-fsanitize=address,undefined)
endif()

# genudc_add_library(name dir deps...): every .cpp below dir; *_avx512.cpp get the AVX-512 flags,
# *_avx512bf16.cpp those plus AVX512-BF16.
function(genudc_add_library name dir)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/*.cpp)
  foreach(s IN LISTS srcs)
    if(s MATCHES "_avx512\\.cpp$")
      set_source_files_properties(${s} PROPERTIES COMPILE_OPTIONS "${GENUDC_AVX512_FLAGS}")
    elseif(s MATCHES "_avx512bf16\\.cpp$")
      set_source_files_properties(${s} PROPERTIES COMPILE_OPTIONS "${GENUDC_AVX512BF16_FLAGS}")
    endif()
  endforeach()
  if(srcs)
    add_library(${name} STATIC ${srcs})
    target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                              $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/genudc>)
    target_link_libraries(${name} PUBLIC ${ARGN})
  else()  # a folder with headers only (so far)
    add_library(${name} INTERFACE)
    target_include_directories(${name} INTERFACE $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}>
                                                 $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}/genudc>)
    target_link_libraries(${name} INTERFACE ${ARGN})
  endif()
endfunction()

# One library per layer; a layer includes only the layers before it:
# tensor -> nn -> udc -> train -> eval -> cli (bench beside cli). udc uses tensor only; eval uses udc.
genudc_add_library(genudc_tensor tensor OpenMP::OpenMP_CXX nlohmann_json::nlohmann_json xsimd_headers)
if(GENUDC_WITH_MPI)  # only tensor/distributed.cpp sees MPI; without it that file is the one-process fallback
  set_source_files_properties(tensor/distributed.cpp PROPERTIES
    COMPILE_DEFINITIONS GENUDC_WITH_MPI INCLUDE_DIRECTORIES "${MPI_CXX_INCLUDE_DIRS}"
    COMPILE_OPTIONS "${MPI_CXX_COMPILE_OPTIONS}")
  target_link_libraries(genudc_tensor PRIVATE MPI::MPI_CXX)
endif()
genudc_add_library(genudc_nn nn genudc_tensor)
genudc_add_library(genudc_udc udc genudc_tensor Eigen3::Eigen OpenMeshCore OpenMeshTools nanoflann::nanoflann ZLIB::ZLIB)
genudc_add_library(genudc_train train genudc_nn genudc_udc)
genudc_add_library(genudc_eval eval genudc_udc)

# The genudc command line: cli/ (the commands) and bench/ (`genudc bench ...`).
file(GLOB cli_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/cli/*.cpp ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
add_executable(genudc ${cli_srcs})
target_link_libraries(genudc PRIVATE genudc_train genudc_eval CLI11::CLI11)
# Maintenance tools (not installed): tools/png_recompress re-encodes PNGs through udc/png.h.
add_executable(png_recompress tools/png_recompress.cpp)
target_link_libraries(png_recompress PRIVATE genudc_udc)

# Embedding (docs/embedding.md): `cmake --install` puts the libraries, their headers (as
# include/genudc/<layer>/*.h, included as "udc/fit.h") and genudcConfig.cmake, so that
# find_package(genudc) + target_link_libraries(app genudc::genudc) work.
add_library(genudc_all INTERFACE)
set_target_properties(genudc_all PROPERTIES EXPORT_NAME genudc)
target_link_libraries(genudc_all INTERFACE genudc_train genudc_eval)
install(TARGETS genudc_tensor genudc_nn genudc_udc genudc_train genudc_eval genudc_all xsimd_headers
        EXPORT genudcTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
install(TARGETS genudc RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
foreach(layer tensor nn udc train eval)
  install(DIRECTORY ${layer} DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/genudc FILES_MATCHING PATTERN "*.h")
endforeach()
install(EXPORT genudcTargets NAMESPACE genudc:: DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/genudc)
include(CMakePackageConfigHelpers)
configure_package_config_file(cmake/genudcConfig.cmake.in ${CMAKE_CURRENT_BINARY_DIR}/genudcConfig.cmake
                              INSTALL_DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/genudc)
write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/genudcConfigVersion.cmake COMPATIBILITY SameMinorVersion)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/genudcConfig.cmake ${CMAKE_CURRENT_BINARY_DIR}/genudcConfigVersion.cmake
        DESTINATION ${CMAKE_INSTALL_LIBDIR}/cmake/genudc)

enable_testing()
add_subdirectory(tests)
if(GENUDC_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
