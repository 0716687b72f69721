# Tests, each with a label so one group runs alone (ctest -L unit): unit (the C
# tests in tests/unit, with the data-driven validation of tests/data), physics
# (the unit tests that check the physics), cli (tests/cli), tyre (tests/tyre:
# `tvsim tire` against an independent Magic Formula evaluation), server
# (tests/server), client (tests/client: the Python client, clients/python),
# browser (tests/browser), lint (tests/lint: formatting and the
# physics references; tests/browser: ESLint over the dashboard; tests/contracts:
# the API documents), contracts (tests/contracts), fuzz (tests/fuzz: libFuzzer
# harnesses, only in a -DTVSIM_FUZZ=ON clang build).
if(TVSIM_FUZZ)
  add_subdirectory(fuzz)
endif()
add_subdirectory(unit)
add_subdirectory(cli)
add_subdirectory(tyre)
add_subdirectory(golden)
if(TVSIM_WITH_FMU)
  add_subdirectory(fmu)
endif()
add_subdirectory(schema)
# The API documents docs/api/*.json: linted, and checked against the prose (contracts).
add_subdirectory(contracts)
add_subdirectory(lint)
if(TVSIM_WITH_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server/CMakeLists.txt)
  add_subdirectory(server)
endif()
if(TVSIM_WITH_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/server/CMakeLists.txt)
  add_subdirectory(client)
endif()
if(TVSIM_WITH_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/browser/CMakeLists.txt)
  add_subdirectory(browser)
endif()
