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
set_tests_properties(lint.clang_format PROPERTIES LABELS "lint" TIMEOUT 120)
