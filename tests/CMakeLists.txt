# SPDX-License-Identifier: MIT
find_package(GTest REQUIRED)
include(GoogleTest)

add_library(tritrace_test_support STATIC support/generators.cpp)
target_link_libraries(tritrace_test_support PUBLIC tritrace PRIVATE tritrace_warnings)

# tt_test(NAME SOURCES... [LABELS quick|slow]): one ctest binary per concern.
function(tt_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE tritrace_test_support GTest::gtest_main tritrace_warnings)
  target_compile_definitions(${name} PRIVATE TT_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             TT_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_LABELS)
    set(ARG_LABELS quick)
  endif()
  gtest_discover_tests(${name} PROPERTIES LABELS "${ARG_LABELS}" DISCOVERY_TIMEOUT 60)
endfunction()

tt_test(geometry_test SOURCES geometry/kernel_test.cpp)
tt_test(io_test SOURCES io/loader_test.cpp)
tt_test(accel_test SOURCES accel/bvh_test.cpp)
tt_test(cli_test SOURCES cli/cli_test.cpp)
target_link_libraries(cli_test PRIVATE nlohmann_json::nlohmann_json)
target_compile_definitions(cli_test PRIVATE TT_CLI_PATH="$<TARGET_FILE:tritrace_cli>")
add_dependencies(cli_test tritrace_cli)
tt_test(api_test SOURCES api/umbrella_test.cpp)

# Every public header compiles on its own (one generated source file per header).
file(GLOB_RECURSE public_headers RELATIVE ${PROJECT_SOURCE_DIR}/include ${PROJECT_SOURCE_DIR}/include/tritrace/*.h)
set(header_check_sources)
foreach(h ${public_headers})
  string(REPLACE "/" "_" stem ${h})
  set(src ${CMAKE_CURRENT_BINARY_DIR}/header_check/${stem}.cpp)
  file(WRITE ${src}.in "#include <${h}>\n#include <${h}>\n")
  configure_file(${src}.in ${src} COPYONLY)
  list(APPEND header_check_sources ${src})
endforeach()
add_library(tritrace_header_check OBJECT ${header_check_sources})
target_link_libraries(tritrace_header_check PRIVATE tritrace tritrace_warnings)
tt_test(robustness_test SOURCES accel/robustness_test.cpp)
tt_test(scene_test SOURCES scene/multi_hit_test.cpp)
tt_test(render_test SOURCES render/render_test.cpp)
tt_test(scene_loader_test SOURCES io/scene_loader_test.cpp)

# MPI: a 2-rank mpirun on localhost against the single-process output (when MPI was found).
if(TARGET MPI::MPI_CXX AND MPIEXEC_EXECUTABLE)
  add_test(NAME mpi_two_ranks COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mpi/mpi_test.sh
           $<TARGET_FILE:tritrace_cli> ${MPIEXEC_EXECUTABLE} ${PROJECT_SOURCE_DIR}
           ${CMAKE_CURRENT_BINARY_DIR}/mpi_test)
  set_tests_properties(mpi_two_ranks PROPERTIES LABELS quick TIMEOUT 300 RUN_SERIAL ON)
endif()
