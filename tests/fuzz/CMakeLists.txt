# libFuzzer targets (clang only; configured by `make fuzz` with -DGENUDC_FUZZ=ON, never part of `make test`).
# Everything in this build is compiled with -fsanitize=fuzzer-no-link,address,undefined (top CMakeLists).
# The loaders of meshes, .udc and point clouds are small: those targets compile just their sources
# (minutes less on 2 cores than instrumenting the whole engine); the checkpoint and run-config targets
# need the tensor / nn libraries and link them.
set(src ${PROJECT_SOURCE_DIR})
add_custom_target(genudc_fuzzers)
add_library(genudc_fuzz_deps INTERFACE)
target_include_directories(genudc_fuzz_deps INTERFACE ${src} ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(genudc_fuzz_deps INTERFACE nlohmann_json::nlohmann_json Eigen3::Eigen OpenMP::OpenMP_CXX)

# The loaders, compiled once (static libraries of just their sources).
function(genudc_fuzz_lib name)
  add_library(${name} STATIC ${ARGN})
  target_link_libraries(${name} PUBLIC genudc_fuzz_deps)
endfunction()
genudc_fuzz_lib(fuzz_lib_fileio ${src}/tensor/fileio.cpp ${src}/tensor/progress.cpp)
genudc_fuzz_lib(fuzz_lib_mesh ${src}/udc/mesh_io.cpp ${src}/udc/mesh_io_ply.cpp)
genudc_fuzz_lib(fuzz_lib_udc ${src}/udc/udc_file.cpp ${src}/tensor/safetensors.cpp)
genudc_fuzz_lib(fuzz_lib_config ${src}/train/run_config.cpp ${src}/train/augment.cpp ${src}/nn/config.cpp)
target_link_libraries(fuzz_lib_config PUBLIC genudc_tensor)  # ModelConfig::latent_shape
genudc_fuzz_lib(fuzz_lib_pointcloud ${src}/eval/pointcloud.cpp)

# genudc_add_fuzzer(name main.cpp libraries...)
function(genudc_add_fuzzer name main)
  add_executable(fuzz_${name} ${main})
  target_link_libraries(fuzz_${name} PRIVATE ${ARGN} genudc_fuzz_deps)
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_dependencies(genudc_fuzzers fuzz_${name})
endfunction()

foreach(fmt obj off ply stl)
  genudc_add_fuzzer(mesh_${fmt} fuzz_mesh.cpp fuzz_lib_mesh fuzz_lib_fileio)
  target_compile_definitions(fuzz_mesh_${fmt} PRIVATE GENUDC_FUZZ_FORMAT="${fmt}")
endforeach()
genudc_add_fuzzer(udc fuzz_udc.cpp fuzz_lib_udc fuzz_lib_fileio)
genudc_add_fuzzer(run_config fuzz_run_config.cpp fuzz_lib_config fuzz_lib_fileio)
genudc_add_fuzzer(pointcloud fuzz_pointcloud.cpp fuzz_lib_pointcloud fuzz_lib_fileio)
genudc_add_fuzzer(checkpoint fuzz_checkpoint.cpp genudc_nn)

# Seed writers (plain programs): the light formats, and checkpoints + run configs (need the nn library).
add_executable(fuzz_seeds fuzz_seeds.cpp)
target_link_libraries(fuzz_seeds PRIVATE fuzz_lib_mesh fuzz_lib_udc fuzz_lib_fileio)
add_executable(fuzz_seeds_nn fuzz_seeds_nn.cpp)
target_link_libraries(fuzz_seeds_nn PRIVATE fuzz_lib_config genudc_nn genudc_fuzz_deps)
add_dependencies(genudc_fuzzers fuzz_seeds fuzz_seeds_nn)
