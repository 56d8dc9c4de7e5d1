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
