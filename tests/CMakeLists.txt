# One Catch2 binary; every tests/*.cpp is part of it, each TEST_CASE is its own ctest test.
file(GLOB test_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cpp)
add_executable(genudc_tests ${test_srcs})
target_link_libraries(genudc_tests PRIVATE genudc_train Catch2::Catch2WithMain)
target_include_directories(genudc_tests PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
target_compile_definitions(genudc_tests PRIVATE
  GENUDC_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  GENUDC_SHARED_DIR="${PROJECT_SOURCE_DIR}/../shared")
include(Catch)
catch_discover_tests(genudc_tests DISCOVERY_MODE PRE_TEST PROPERTIES ENVIRONMENT "OMP_NUM_THREADS=2;OMP_WAIT_POLICY=passive")
