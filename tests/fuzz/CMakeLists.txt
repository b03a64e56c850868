# libFuzzer targets (clang only; configured by `make fuzz` with -DGENUDC_FUZZ=ON, never part of `make test`).
# Everything in this build is compiled with -fsanitize=fuzzer-no-link,address,undefined at -O1 (top CMakeLists).
# Only the loaders are compiled, once, into one small library: the tensor engine's kernels, ops and
# layers are never built here (the checkpoint target loads into fuzz_model.h's TinyModel, not an
# nn::Linear, whose forward pulls in the whole engine). tensor/distributed.cpp is its one-process
# fallback here (the MPI define is set on it in the top folder only).
set(src ${PROJECT_SOURCE_DIR})
add_custom_target(genudc_fuzzers)

add_library(genudc_fuzz_loaders STATIC
  ${src}/tensor/fileio.cpp ${src}/tensor/progress.cpp ${src}/tensor/distributed.cpp    # files, progress, ranks
  ${src}/tensor/tensor.cpp ${src}/tensor/storage.cpp ${src}/tensor/autograd.cpp ${src}/tensor/rng.cpp
  ${src}/tensor/safetensors.cpp ${src}/tensor/profiler.cpp ${src}/tensor/cpu.cpp          # containers, op timing hooks
  ${src}/tensor/strided_copy.cpp ${src}/tensor/precision.cpp ${src}/tensor/kernels/bf16.cpp  # Tensor::copy_, precision
  ${src}/tensor/kernels/normal.cpp                                                        # Tensor::normal
  ${src}/nn/module.cpp ${src}/nn/adamw.cpp ${src}/nn/adamw_kernel.cpp ${src}/nn/checkpoint.cpp      # checkpoints
  ${src}/nn/config.cpp
  ${src}/train/run_config.cpp ${src}/train/augment.cpp                                    # run configs
  ${src}/udc/mesh_io.cpp ${src}/udc/mesh_io_ply.cpp ${src}/udc/udc_file.cpp                # meshes, .udc
  ${src}/eval/pointcloud.cpp)                                                             # .npy, .xyz
target_include_directories(genudc_fuzz_loaders PUBLIC ${src} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(genudc_fuzz_loaders PUBLIC nlohmann_json::nlohmann_json Eigen3::Eigen OpenMP::OpenMP_CXX)
target_precompile_headers(genudc_fuzz_loaders PRIVATE <nlohmann/json.hpp>)  # 6 of its sources parse JSON

# genudc_add_fuzzer(name main.cpp): a libFuzzer executable over the loaders.
function(genudc_add_fuzzer name main)
  add_executable(fuzz_${name} ${main})
  target_link_libraries(fuzz_${name} PRIVATE genudc_fuzz_loaders)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(genudc_fuzzers fuzz_${name})
endfunction()

foreach(fmt obj off ply stl)
  genudc_add_fuzzer(mesh_${fmt} fuzz_mesh.cpp)
  target_compile_definitions(fuzz_mesh_${fmt} PRIVATE GENUDC_FUZZ_FORMAT="${fmt}")
endforeach()
genudc_add_fuzzer(udc fuzz_udc.cpp)
genudc_add_fuzzer(run_config fuzz_run_config.cpp)
genudc_add_fuzzer(pointcloud fuzz_pointcloud.cpp)
genudc_add_fuzzer(checkpoint fuzz_checkpoint.cpp)

# Seed writers (plain programs over the same library): meshes, .udc, point clouds; checkpoints, run configs.
foreach(seeds fuzz_seeds fuzz_seeds_nn)
  add_executable(${seeds} ${seeds}.cpp)
  target_link_libraries(${seeds} PRIVATE genudc_fuzz_loaders)
  add_dependencies(genudc_fuzzers ${seeds})
endforeach()
