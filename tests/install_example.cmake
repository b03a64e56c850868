# ctest install_example: cmake --install of this build into a temporary prefix, then configure,
# build and run examples/embed against it (find_package(genudc), genudc::genudc).
# -D BUILD_DIR=, SOURCE_DIR=, WORK_DIR=
file(REMOVE_RECURSE ${WORK_DIR})
# The mesh to fit: a unit cube, written here (no mesh files in the repository).
set(MESH ${WORK_DIR}/cube.obj)
file(WRITE ${MESH} "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1\n"
     "f 1 3 2\nf 1 4 3\nf 5 6 7\nf 5 7 8\nf 1 2 6\nf 1 6 5\nf 2 3 7\nf 2 7 6\nf 3 4 8\nf 3 8 7\nf 4 1 5\nf 4 5 8\n")
function(run)
  execute_process(COMMAND ${ARGN} RESULT_VARIABLE rc OUTPUT_VARIABLE out ERROR_VARIABLE err)
  if(NOT rc EQUAL 0)
    message(FATAL_ERROR "failed (${rc}): ${ARGN}\n${out}\n${err}")
  endif()
  message(STATUS "${out}")
endfunction()
run(${CMAKE_COMMAND} --install ${BUILD_DIR} --prefix ${WORK_DIR}/prefix)
run(${CMAKE_COMMAND} -S ${SOURCE_DIR}/examples/embed -B ${WORK_DIR}/build -DCMAKE_PREFIX_PATH=${WORK_DIR}/prefix
    -DCMAKE_BUILD_TYPE=Release)
run(${CMAKE_COMMAND} --build ${WORK_DIR}/build)
file(MAKE_DIRECTORY ${WORK_DIR}/out)
run(${WORK_DIR}/build/embed ${MESH} ${SOURCE_DIR}/models/chairs-32 ${WORK_DIR}/out)
foreach(f fitted.obj sample_0000.obj)
  if(NOT EXISTS ${WORK_DIR}/out/${f})
    message(FATAL_ERROR "examples/embed wrote no ${f}")
  endif()
endforeach()
file(REMOVE_RECURSE ${WORK_DIR})
