# Browser tests of the dashboard (web/): playwright-core (npm: tests/browser/package.json)
# drives Debian's chromium, headless, against the real `tvsim serve` on a free
# loopback port; a smoke test does the same in Debian's firefox-esr over WebDriver
# BiDi. Before ctest:
#   apt-get install chromium firefox-esr
#   npm ci --prefix web && npm ci --prefix tests/browser
# (node >= 20). Screenshots go to ${CMAKE_BINARY_DIR}/screenshots (CI artifacts).
# ESLint over web/js and these tests is here too (lint.eslint, label lint).
# Self-contained: the top level only needs add_subdirectory(browser).
find_program(TVSIM_NODE NAMES node nodejs)
if(TVSIM_NODE)
  add_test(NAME browser.dashboard
           COMMAND ${TVSIM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/dashboard.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --out ${CMAKE_BINARY_DIR}/screenshots
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  # The Tyres view (web/js/tyres.js): curves from POST /api/v1/tyres/curves, live
  # operating points; screenshots tyres-1280.png and tyres-1920.png.
  add_test(NAME browser.tyres
           COMMAND ${TVSIM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/tyres.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --out ${CMAKE_BINARY_DIR}/screenshots
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.tyres PROPERTIES LABELS "browser" TIMEOUT 600)
  # The documentation the server serves, as docs.html renders it (js/docs.js), and
  # every link to it the dashboard makes; screenshots docs-1280.png, docs-1920.png.
  add_test(NAME browser.docs
           COMMAND ${TVSIM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/docs.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --out ${CMAKE_BINARY_DIR}/screenshots
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.docs PROPERTIES LABELS "browser" TIMEOUT 300)
  # Firefox (Debian's firefox-esr over WebDriver BiDi): skipped (77) when absent.
  add_test(NAME browser.firefox
           COMMAND ${TVSIM_NODE} --experimental-websocket ${CMAKE_CURRENT_SOURCE_DIR}/firefox.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --out ${CMAKE_BINARY_DIR}/screenshots
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.firefox PROPERTIES LABELS "browser" TIMEOUT 300 SKIP_RETURN_CODE 77)
  # Compare, plot export and the persisted layout (compare.test.mjs, chromium), and
  # the pure parts of those modules (node's test runner).
  add_test(NAME browser.compare
           COMMAND ${TVSIM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/compare.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --out ${CMAKE_BINARY_DIR}/screenshots
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.compare PROPERTIES LABELS "browser" TIMEOUT 600)
  add_test(NAME browser.compare_modules
           COMMAND ${TVSIM_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/compare-modules.test.mjs
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.compare_modules PROPERTIES LABELS "browser" TIMEOUT 60)
  # The dashboard against a server with an API key (web/js/auth.js).
  add_test(NAME browser.auth
           COMMAND ${TVSIM_NODE} ${CMAKE_CURRENT_SOURCE_DIR}/auth.test.mjs
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.auth PROPERTIES LABELS "browser" TIMEOUT 300)
  # The page's pure modules (no browser, no npm packages): node's own test runner.
  add_test(NAME browser.modules
           COMMAND ${TVSIM_NODE} --test ${CMAKE_CURRENT_SOURCE_DIR}/modules.test.mjs
           WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR})
  set_tests_properties(browser.modules PROPERTIES LABELS "browser" TIMEOUT 60)
  # ESLint (web/eslint.config.js, from web/package.json's devDependencies: npm ci
  # --prefix web) over the page's modules and these tests; any problem fails.
  set(TVSIM_ESLINT ${PROJECT_SOURCE_DIR}/web/node_modules/eslint/bin/eslint.js)
  add_test(NAME lint.eslint
           COMMAND ${TVSIM_NODE} ${TVSIM_ESLINT} --config web/eslint.config.js --max-warnings 0
                   web/js tests/browser web/eslint.config.js
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  # The same configuration refuses a file made to fail.
  add_test(NAME lint.eslint_selftest
           COMMAND ${TVSIM_NODE} ${TVSIM_ESLINT} --config web/eslint.config.js --no-ignore
                   tests/browser/lint-fixtures/bad.mjs
           WORKING_DIRECTORY ${PROJECT_SOURCE_DIR})
  set_tests_properties(lint.eslint_selftest PROPERTIES
    PASS_REGULAR_EXPRESSION "Expected '===' and instead saw '=='.*'undefinedThing' is not defined.*2 problems")
  set_tests_properties(lint.eslint lint.eslint_selftest PROPERTIES LABELS "lint" TIMEOUT 120)
  # The dashboard's downloads against a live session: the page's modules (node)
  # build the replay scenario, CSV and MAT; tvsim run replays it (python3-scipy).
  add_test(NAME browser.replay
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/replay_test.py
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR} --node ${TVSIM_NODE})
  set_tests_properties(browser.replay PROPERTIES LABELS "browser" TIMEOUT 300)
else()
  # No node: say so in the test result instead of passing by omission.
  message(WARNING "node not found: browser.dashboard and lint.eslint will fail (install node >= 20)")
  add_test(NAME browser.dashboard COMMAND ${CMAKE_COMMAND} -E false)
  add_test(NAME lint.eslint COMMAND ${CMAKE_COMMAND} -E false)
  set_tests_properties(lint.eslint PROPERTIES LABELS "lint")
endif()
set_tests_properties(browser.dashboard PROPERTIES LABELS "browser" TIMEOUT 600)
