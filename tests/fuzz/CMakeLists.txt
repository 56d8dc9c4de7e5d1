# SPDX-License-Identifier: MIT
# libFuzzer targets, one per parser (clang only; configure with -DTT_FUZZ=ON and
# -DTT_SANITIZE=address,undefined,fuzzer-no-link, as tools/fuzz.sh does).
foreach(target obj ply rays)
  add_executable(fuzz_${target} fuzz_${target}.cpp)
  target_link_libraries(fuzz_${target} PRIVATE tritrace tritrace_warnings)
  target_link_options(fuzz_${target} PRIVATE -fsanitize=fuzzer)
endforeach()
