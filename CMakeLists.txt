# SPDX-License-Identifier: MIT
cmake_minimum_required(VERSION 3.21)
project(tritrace VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()
set(CMAKE_CXX_FLAGS_RELEASE "-O3 -DNDEBUG")

option(TT_NATIVE "Compile everything with -march=native (off: portable, SIMD by run-time dispatch)" OFF)
option(TT_WERROR "Treat warnings as errors (CI)" OFF)
option(TT_BUILD_TESTS "Build the tests" ${PROJECT_IS_TOP_LEVEL})
option(TT_BUILD_BENCH "Build the benchmarks" ${PROJECT_IS_TOP_LEVEL})
set(TT_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined or thread")
option(TT_FUZZ "Build the libFuzzer targets (clang; see tools/fuzz.sh)" OFF)
option(TT_PYTHON "Build the Python module where pybind11 and NumPy are found" ON)
option(TT_MPI "Build MPI support into the tritrace tool where MPI is found" ON)

find_package(TBB REQUIRED)
find_package(fmt REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json REQUIRED)

add_library(tritrace_warnings INTERFACE)
target_compile_options(tritrace_warnings INTERFACE -Wall -Wextra -Wpedantic -Wshadow
                       $<$<BOOL:${TT_WERROR}>:-Werror>)
# Identical hits across compilers: no FMA contraction (docs/decisions/0001-fp-contract.md).
add_library(tritrace_flags INTERFACE)
target_compile_options(tritrace_flags INTERFACE -ffp-contract=off $<$<BOOL:${TT_NATIVE}>:-march=native>)
if(TT_SANITIZE)
  target_compile_options(tritrace_flags INTERFACE -fsanitize=${TT_SANITIZE} -fno-omit-frame-pointer
                         -fno-sanitize-recover=all)
  target_link_options(tritrace_flags INTERFACE -fsanitize=${TT_SANITIZE})
endif()

function(tritrace_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR}/include)
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} tritrace_flags PRIVATE ${ARG_PRIVATE_DEPS} tritrace_warnings)
  set_target_properties(${name} PROPERTIES POSITION_INDEPENDENT_CODE ON)
  # PIC (for the Python module) lets GCC assume any exported function may be interposed, so it
  # would not inline one into another even in the same file (Bvh::intersect called
  # traversal_view() once per ray). Nothing interposes the library's own functions.
  target_compile_options(${name} PRIVATE $<$<CXX_COMPILER_ID:GNU>:-fno-semantic-interposition>)
endfunction()

# The layers of docs/architecture.md; each links only the ones below it.
tritrace_library(tritrace_core SOURCES src/core/parallel.cpp src/core/file.cpp src/core/memory.cpp
                 PRIVATE_DEPS TBB::tbb)
tritrace_library(tritrace_geometry SOURCES src/geometry/mesh.cpp DEPS tritrace_core)
add_subdirectory(src/accel)
tritrace_library(tritrace_scene SOURCES src/scene/scene.cpp src/scene/accelerators.cpp
                 src/scene/multi_hit.cpp
                 DEPS tritrace_accel)
tritrace_library(tritrace_io SOURCES src/io/obj_reader.cpp src/io/ply_reader.cpp
                 src/io/mesh_loader.cpp src/io/ray_file.cpp src/io/mtl_reader.cpp
                 src/io/stl_reader.cpp src/io/gltf_reader.cpp src/io/scene_loader.cpp
                 DEPS tritrace_geometry PRIVATE_DEPS nlohmann_json::nlohmann_json)
find_package(OpenEXR CONFIG REQUIRED)
tritrace_library(tritrace_render SOURCES src/render/camera.cpp src/render/image.cpp
                 src/render/headlight.cpp src/render/ray_sets.cpp src/render/texture.cpp
                 src/render/exr_io.cpp src/render/render_scene.cpp src/render/path_tracer.cpp
                 src/render/render_options.cpp
                 DEPS tritrace_scene tritrace_io PRIVATE_DEPS OpenEXR::OpenEXR nlohmann_json::nlohmann_json)

add_library(tritrace INTERFACE)
target_link_libraries(tritrace INTERFACE tritrace_render tritrace_io)

add_executable(tritrace_cli src/cli/main.cpp src/cli/options.cpp src/cli/scene_setup.cpp
               src/cli/render_command.cpp src/cli/trace_command.cpp src/cli/info_command.cpp
               src/cli/rays_command.cpp)
set_target_properties(tritrace_cli PROPERTIES OUTPUT_NAME tritrace)
if(TT_MPI)
  find_package(MPI COMPONENTS CXX)
  if(MPI_CXX_FOUND)
    target_sources(tritrace_cli PRIVATE src/cli/mpi_driver.cpp)
    target_compile_definitions(tritrace_cli PRIVATE TT_HAVE_MPI=1)
    target_link_libraries(tritrace_cli PRIVATE MPI::MPI_CXX)
    message(STATUS "tritrace: MPI support on (${MPI_CXX_LIBRARY_VERSION_STRING})")
  else()
    message(STATUS "tritrace: MPI not found (libopenmpi-dev): the tool runs on one process")
  endif()
endif()
target_link_libraries(tritrace_cli PRIVATE tritrace CLI11::CLI11 fmt::fmt nlohmann_json::nlohmann_json
                      tritrace_warnings)
install(TARGETS tritrace_cli RUNTIME DESTINATION bin)

if(TT_BUILD_TESTS)
  enable_testing()
endif()
# Python: Debian's interpreter (the one python3-numpy is for) unless told otherwise.
if(TT_PYTHON)
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module NumPy)
  find_package(pybind11 CONFIG QUIET)
  if(Python3_FOUND AND Python3_NumPy_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(STATUS "Python module not built: needs pybind11-dev, python3-dev and python3-numpy")
  endif()
endif()
if(TT_BUILD_TESTS)
  add_subdirectory(tests)
endif()
if(TT_BUILD_BENCH)
  add_subdirectory(bench)
endif()
if(TT_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
