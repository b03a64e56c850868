# A program that uses genudc as a library, built against an installed genudc:
#   cmake --install BUILD --prefix PREFIX
#   cmake -S examples/embed -B embed-build -DCMAKE_PREFIX_PATH=PREFIX && cmake --build embed-build
cmake_minimum_required(VERSION 3.25)
project(genudc_embed LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(genudc REQUIRED)
add_executable(embed main.cpp)
target_link_libraries(embed PRIVATE genudc::genudc)
