# Golden results (label physics): every bundled scenario against
# scenarios/golden/<name>.json, at the stored solver tolerances and at tolerances
# ten times tighter (docs/golden.md); and the check itself.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME golden_scenarios
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/golden.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(golden_scenarios PROPERTIES LABELS "physics;golden" TIMEOUT 900)
add_test(NAME golden_selftest
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/golden.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR} --selftest)
set_tests_properties(golden_selftest PROPERTIES LABELS "physics;golden")
