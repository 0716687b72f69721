# The machine-readable API documents (docs/api/openapi.json, docs/api/asyncapi.json):
# linted with Redocly CLI and @asyncapi/parser, from tests/contracts/package-lock.json
# (npm ci --prefix tests/contracts; tests/install-deps.sh does it; nothing is
# fetched at test time). Each linter also refuses a fixture made to fail.
find_program(TVSIM_CONTRACTS_NODE NAMES node nodejs)
find_package(Python3 REQUIRED COMPONENTS Interpreter)
if(TVSIM_CONTRACTS_NODE)
  add_test(NAME lint.openapi
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/lint_openapi.py
                   --tvsim $<TARGET_FILE:tvsim> --node ${TVSIM_CONTRACTS_NODE}
                   ${PROJECT_SOURCE_DIR}/docs/api/openapi.json)
  add_test(NAME lint.openapi_selftest
           COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/lint_openapi.py
                   --tvsim $<TARGET_FILE:tvsim> --node ${TVSIM_CONTRACTS_NODE}
                   ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/bad-openapi.json)
  set_tests_properties(lint.openapi_selftest PROPERTIES
    PASS_REGULAR_EXPRESSION "no-unresolved-refs.*redocly lint bad-openapi.json: exit 1")
  add_test(NAME lint.asyncapi
           COMMAND ${TVSIM_CONTRACTS_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/lint_asyncapi.mjs
                   ${PROJECT_SOURCE_DIR}/docs/api/asyncapi.json)
  add_test(NAME lint.asyncapi_selftest
           COMMAND ${TVSIM_CONTRACTS_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/lint_asyncapi.mjs
                   ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/bad-asyncapi.json)
  set_tests_properties(lint.asyncapi_selftest PROPERTIES
    PASS_REGULAR_EXPRESSION "Did you mean \"object\".*'#/channels/session/messages/pong' does not exist.*[1-9][0-9]* errors")
else()
  message(WARNING "node not found: lint.openapi and lint.asyncapi will fail (install node >= 20)")
  add_test(NAME lint.openapi COMMAND ${CMAKE_COMMAND} -E false)
  add_test(NAME lint.openapi_selftest COMMAND ${CMAKE_COMMAND} -E false)
  add_test(NAME lint.asyncapi COMMAND ${CMAKE_COMMAND} -E false)
  add_test(NAME lint.asyncapi_selftest COMMAND ${CMAKE_COMMAND} -E false)
endif()
set_tests_properties(lint.openapi lint.openapi_selftest lint.asyncapi lint.asyncapi_selftest
                     PROPERTIES LABELS "lint;contracts" TIMEOUT 300)
# The prose (docs/rest.md, docs/protocol.md) and the dashboard (web/js) against the
# documents and `tvsim presets`, and every example in the documents against its
# schema (python3-jsonschema, Debian); the self-test runs it on pages and a module
# made to drift, and wants each kind of drift reported.
add_test(NAME contracts.docs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_docs.py
                 --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR})
set(_drift ${CMAKE_CURRENT_SOURCE_DIR}/fixtures/drift)
add_test(NAME contracts.docs_selftest
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_docs.py
                 --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                 --rest ${_drift}/rest.md --protocol ${_drift}/protocol.md --web ${_drift}/js)
set_tests_properties(contracts.docs_selftest PROPERTIES PASS_REGULAR_EXPRESSION
  "GET /api/v1/nothing is not in openapi.json.*error 404 gone is not.*/uptime.*`tracez` is not in openapi.json.*'rate' was unexpected.*`teleport`.*field `rtae`.*'epoch' is a required property.*`bad_mood`.*'warp' is not a client message.*'frames' is not a server message.*/api/v1/batch is not in openapi.json.*presets.controller.modes is not in")
set_tests_properties(contracts.docs contracts.docs_selftest PROPERTIES LABELS "contracts" TIMEOUT 300)
