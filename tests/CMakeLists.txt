# One Catch2 binary; every tests/*.cpp is part of it, each TEST_CASE is its own ctest test.
file(GLOB test_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)

# ctest names come from TEST_CASE names through a CMake list: a '[' or ']' in a name merges tests
# silently (brackets suspend list splitting). Refuse such names at configure time.
foreach(src IN LISTS test_srcs)
  file(STRINGS ${src} bad REGEX "TEST_CASE\\(\"[^\"]*[][]")
  if(bad)
    message(FATAL_ERROR "${src}: a TEST_CASE name contains '[' or ']' (breaks ctest discovery): ${bad}")
  endif()
endforeach()

add_executable(genudc_tests ${test_srcs})
target_link_libraries(genudc_tests PRIVATE genudc_train genudc_eval Catch2::Catch2WithMain)
target_include_directories(genudc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_precompile_headers(genudc_tests PRIVATE <catch2/catch.hpp>)
target_compile_definitions(genudc_tests PRIVATE
  GENUDC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GENUDC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
# test_distributed.cpp runs the command line, under mpirun when genudc has MPI.
add_dependencies(genudc_tests genudc)
set(dist_defs GENUDC_BINARY="$<TARGET_FILE:genudc>")
if(GENUDC_WITH_MPI)
  list(APPEND dist_defs GENUDC_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
set_source_files_properties(test_distributed.cpp PROPERTIES COMPILE_DEFINITIONS "${dist_defs}" SKIP_PRECOMPILE_HEADERS ON)
include(Catch)
catch_discover_tests(genudc_tests DISCOVERY_MODE PRE_TEST PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")
