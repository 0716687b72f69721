add_executable(tvsim_bench bench_core.c)
target_link_libraries(tvsim_bench PRIVATE tvsim_core)
if(TVSIM_WITH_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/load/CMakeLists.txt)
  add_subdirectory(load)
endif()
# The JSON of bench/run has the agreed shape (a very short run; no time asserted).
add_test(NAME bench_json_shape
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_json.py
                 $<TARGET_FILE:tvsim_bench> ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(bench_json_shape PROPERTIES LABELS "unit" TIMEOUT 120)
# bench/soak's JSON has its shape (5 sessions for 3 s against a fresh server; no
# time or figure asserted).
if(TVSIM_WITH_SERVER)
  add_test(NAME bench_soak_shape
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_soak.py
                   $<TARGET_FILE:tvsim> ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(bench_soak_shape PROPERTIES LABELS "server" TIMEOUT 600)
endif()
