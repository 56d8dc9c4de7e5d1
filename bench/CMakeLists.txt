# SPDX-License-Identifier: MIT
# Benchmarks: Google Benchmark micro-benchmarks, and the side-by-side comparison with Embree
# (built only when Debian's libembree-dev is installed; the library never needs it).
find_package(benchmark QUIET)
if(benchmark_FOUND)
  add_executable(intersect_bench intersect_bench.cpp)
  target_link_libraries(intersect_bench PRIVATE tritrace tritrace_test_support benchmark::benchmark tritrace_warnings)
endif()
# The node-width measurement (docs/benchmarks.md, "Node width"): x86-64 with AVX2 at run time.
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  add_executable(node_width node_width.cpp node_width8.cpp node_width16.cpp)
  set_source_files_properties(node_width8.cpp PROPERTIES COMPILE_OPTIONS "-mavx2")
  set_source_files_properties(node_width16.cpp PROPERTIES COMPILE_OPTIONS "-mavx2;-mavx512f")
  target_link_libraries(node_width PRIVATE tritrace fmt::fmt tritrace_warnings)
  if(TT_BUILD_TESTS)
    # A smoke run on the bundled example: the three widths' walks must give the library's hits.
    add_test(NAME bench_node_width_hits
             COMMAND node_width --repeat 1 --size 128 ${PROJECT_SOURCE_DIR}/examples/bunny.obj)
    set_tests_properties(bench_node_width_hits PROPERTIES SKIP_RETURN_CODE 77 LABELS bench)
  endif()
endif()
find_package(embree 3 QUIET)
if(embree_FOUND)
  # One single-ray pass for valgrind's simulators (bench/jump_sim.sh).
  add_executable(jump_sim jump_sim.cpp)
  target_link_libraries(jump_sim PRIVATE tritrace embree)
  add_executable(compare_embree compare_embree.cpp)
  target_link_libraries(compare_embree PRIVATE tritrace embree fmt::fmt nlohmann_json::nlohmann_json)
  if(TARGET tritrace_test_support) # for --leaks: the watertightness tests' spheres and targets
    target_link_libraries(compare_embree PRIVATE tritrace_test_support)
    target_compile_definitions(compare_embree PRIVATE TT_HAVE_TEST_SUPPORT=1)
    # Where Embree is installed: the count runs and tritrace leaks nothing (exit 1 otherwise).
    add_test(NAME bench_embree_leaks COMMAND compare_embree --leaks)
    set_tests_properties(bench_embree_leaks PROPERTIES LABELS bench)
  endif()
else()
  message(STATUS "Embree 3 not found: bench/compare_embree is not built (apt-get install libembree-dev)")
endif()
# Two builds of the library in one process, taking turns (bench/ab.sh): the shim as this tree's
# shared object, and the driver that loads two of them. Each shim keeps the library's symbols
# to itself (-Bsymbolic, --exclude-libs), so two revisions cannot call into each other.
add_library(tritrace_ab MODULE ab_shim.cpp)
target_link_libraries(tritrace_ab PRIVATE tritrace tritrace_warnings)
target_link_options(tritrace_ab PRIVATE -Wl,-Bsymbolic -Wl,--exclude-libs,ALL)
add_executable(ab_driver ab_driver.cpp)
target_link_libraries(ab_driver PRIVATE CLI11::CLI11 fmt::fmt ${CMAKE_DL_LIBS} tritrace_flags
                      tritrace_warnings)
if(TT_BUILD_TESTS)
  # The same build twice on the bundled example: the driver runs, and one build agrees with
  # itself (exit 3 if the hits differed).
  add_test(NAME bench_ab_same_build
           COMMAND ab_driver --rounds 1 --build-rounds 1 --width 64 $<TARGET_FILE:tritrace_ab>
                   $<TARGET_FILE:tritrace_ab> ${PROJECT_SOURCE_DIR}/examples/bunny.obj)
  set_tests_properties(bench_ab_same_build PROPERTIES LABELS bench)
endif()
