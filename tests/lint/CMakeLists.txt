# Checks of the tree itself (label lint): C formatting and the physics references.
find_program(TVSIM_CLANG_FORMAT NAMES clang-format clang-format-14)
if(TVSIM_CLANG_FORMAT)
  add_test(NAME lint.clang_format
           COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/check_format.sh ${TVSIM_CLANG_FORMAT}
                   ${PROJECT_SOURCE_DIR})
else()
  # No clang-format: say so in the test result instead of passing by omission.
  message(WARNING "clang-format not found: lint.clang_format will fail (apt-get install clang-format)")
  add_test(NAME lint.clang_format COMMAND ${CMAKE_COMMAND} -E false)
endif()
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME docs.references
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_physics_refs.py
                 ${PROJECT_SOURCE_DIR})
# The checker itself catches a missing section, a range and a function that is only called.
add_test(NAME docs.references_selftest
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_physics_refs.py
                 ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/bad_refs)
set_tests_properties(docs.references_selftest PROPERTIES
  PASS_REGULAR_EXPRESSION "physics.md §3.2: no such section.*physics.md §2: no such section.*fixture_missing\\(\\) is not defined.*4 problem")
set_tests_properties(lint.clang_format docs.references docs.references_selftest
                     PROPERTIES LABELS "lint" TIMEOUT 120)
