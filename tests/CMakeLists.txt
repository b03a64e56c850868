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
  GENUDC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared"
  GENUDC_BINARY="$<TARGET_FILE:genudc>")  # the fault-injection tests run the real command line
add_dependencies(genudc_tests genudc)
# test_distributed.cpp runs the command line under mpirun when genudc has MPI.
if(GENUDC_WITH_MPI)
  set_source_files_properties(test_distributed.cpp PROPERTIES COMPILE_DEFINITIONS GENUDC_MPIEXEC="${MPIEXEC_EXECUTABLE}")
endif()
set_source_files_properties(test_distributed.cpp PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
include(Catch)
catch_discover_tests(genudc_tests DISCOVERY_MODE PRE_TEST PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2")

# The embedding example, built against `cmake --install` of this build (tests/install_example.cmake).
# Not in the sanitizer build: its static libraries reference the ASan / UBSan runtimes, which an
# outside project linking them would have to ask for itself (the packaging is checked by the
# plain build).
if(NOT GENUDC_SANITIZE)
  add_test(NAME install_example
           COMMAND ${CMAKE_COMMAND} -DBUILD_DIR=${PROJECT_BINARY_DIR} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
                   -DWORK_DIR=${PROJECT_BINARY_DIR}/install_example
                   -P ${CMAKE_CURRENT_SOURCE_DIR}/install_example.cmake)
  set_tests_properties(install_example PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2" TIMEOUT 600)
endif()
