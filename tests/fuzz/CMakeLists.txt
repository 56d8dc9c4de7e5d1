# SPDX-License-Identifier: MIT
# libFuzzer targets, one per parser or file loader (clang only; configure with -DTT_FUZZ=ON and
# -DTT_SANITIZE=address,undefined,fuzzer-no-link, as tools/fuzz.sh does).
add_executable(fuzz_obj fuzz_mesh.cpp)
add_executable(fuzz_ply fuzz_mesh.cpp)
target_compile_definitions(fuzz_ply PRIVATE TT_FUZZ_PLY=1)
add_executable(fuzz_rays fuzz_rays.cpp)
add_executable(fuzz_scene fuzz_scene.cpp)
add_executable(fuzz_bvh fuzz_bvh.cpp)
foreach(target fuzz_obj fuzz_ply fuzz_rays fuzz_scene fuzz_bvh)
  target_link_libraries(${target} PRIVATE tritrace tritrace_warnings)
  target_link_options(${target} PRIVATE -fsanitize=fuzzer)
endforeach()
