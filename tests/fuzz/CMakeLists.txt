# libFuzzer harnesses (tests/fuzz/README.md), built only in a clang tree
# configured with -DTVSIM_FUZZ=ON (tests/run-all.sh makes build-fuzz). Each ctest
# entry runs one harness for a short bounded time over its seed corpora under
# ASan/UBSan, then replays the regression inputs in corpus/NAME/ (every crash or
# timeout ever found). bench/fuzz runs them for as long as asked.
set(TVSIM_FUZZ_SECONDS 20 CACHE STRING "Seconds each fuzz test runs its harness")
set(_fuzz_dir ${CMAKE_CURRENT_SOURCE_DIR})

add_executable(fuzz_scenario fuzz_scenario.c)
target_link_libraries(fuzz_scenario PRIVATE tvsim_core cjson)
add_executable(fuzz_tir fuzz_tir.c)
target_link_libraries(fuzz_tir PRIVATE tvsim_core)
add_executable(fuzz_design fuzz_design.c ${PROJECT_SOURCE_DIR}/server/serve_design.c)
target_include_directories(fuzz_design PRIVATE ${PROJECT_SOURCE_DIR}/server)
target_link_libraries(fuzz_design PRIVATE tvsim_core cjson m)
set(_fuzzers scenario tir design)
if(TARGET tvsim_serve_lib)
  # The server's handlers in-process (server/CMakeLists.txt builds tvsim_serve_lib).
  add_executable(fuzz_ws fuzz_ws.c fuzz_server.c)
  target_link_libraries(fuzz_ws PRIVATE tvsim_serve_lib)
  target_compile_definitions(fuzz_ws PRIVATE TVSIM_FUZZ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  add_executable(fuzz_rest fuzz_rest.c fuzz_server.c)
  target_link_libraries(fuzz_rest PRIVATE tvsim_serve_lib)
  target_compile_definitions(fuzz_rest PRIVATE TVSIM_FUZZ_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  list(APPEND _fuzzers ws rest)
endif()
list(TRANSFORM _fuzzers PREPEND fuzz_ OUTPUT_VARIABLE _fuzz_targets)
add_custom_target(tvsim_fuzzers DEPENDS ${_fuzz_targets})

# name: harness, dictionary, seed directories (from the tree's own data)
set(_seeds_scenario "${PROJECT_SOURCE_DIR}/scenarios;${PROJECT_SOURCE_DIR}/tests/data/good;${PROJECT_SOURCE_DIR}/tests/data/bad;${PROJECT_SOURCE_DIR}/tests/data/presets;${PROJECT_SOURCE_DIR}/tests/data/friction")
set(_seeds_tir "${PROJECT_SOURCE_DIR}/scenarios/tyres;${PROJECT_SOURCE_DIR}/tests/data/tir_good;${PROJECT_SOURCE_DIR}/tests/data/tir_bad")
set(_seeds_design "${_fuzz_dir}/seeds/design")
set(_seeds_ws "${_fuzz_dir}/seeds/ws")
set(_seeds_rest "${_fuzz_dir}/seeds/rest")
foreach(name ${_fuzzers})
  target_link_options(fuzz_${name} PRIVATE -fsanitize=fuzzer)
  add_test(NAME fuzz.${name}
           COMMAND ${CMAKE_COMMAND} -E env bash ${_fuzz_dir}/run.sh
                   $<TARGET_FILE:fuzz_${name}> ${_fuzz_dir}/${name}.dict
                   ${_fuzz_dir}/corpus/${name} ${TVSIM_FUZZ_SECONDS} ${_seeds_${name}})
  set_tests_properties(fuzz.${name} PROPERTIES LABELS "fuzz" TIMEOUT 600)
endforeach()
