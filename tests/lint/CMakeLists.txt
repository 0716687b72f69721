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
# The Dockerfile against the binary it would hold (no Docker engine runs here to
# build it): unprivileged user, volume, health check, options, linked libraries.
# Only in a plain build: the image holds one, and a sanitizer build links more.
if(NOT TVSIM_SANITIZE AND NOT TVSIM_TSAN AND NOT TVSIM_FUZZ)
add_test(NAME lint.dockerfile
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_dockerfile.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR}/Dockerfile
                 ${PROJECT_SOURCE_DIR}/tests/install-deps.sh)
add_test(NAME lint.dockerfile_selftest
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/check_dockerfile.py
                 $<TARGET_FILE:tvsim> ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/bad_docker/Dockerfile
                 ${PROJECT_SOURCE_DIR}/tests/install-deps.sh)
set_tests_properties(lint.dockerfile_selftest PROPERTIES
  PASS_REGULAR_EXPRESSION "USER root is root.*no VOLUME.*no HEALTHCHECK.*TVSIM_NO_SUCH_OPTION is not.*")
set_tests_properties(lint.dockerfile lint.dockerfile_selftest PROPERTIES LABELS "lint" TIMEOUT 120)
endif()
set_tests_properties(lint.clang_format docs.references docs.references_selftest
                     PROPERTIES LABELS "lint" TIMEOUT 120)
