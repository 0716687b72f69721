# The Python client (clients/python): its REST and WebSocket sides against the
# real `tvsim serve` (started by tests/server/harness.py), its examples, and an
# offline `pip install` of the package. Run by the same /usr/bin/python3 as the
# server tests (python3-websockets; numpy from python3-scipy).
set(_tvsim_client_tests test_rest test_session test_examples)
# ThreadSanitizer runs the server several times slower (the tests scale their
# bounds by TVSIM_TEST_TIME_SCALE, which tests/run-all.sh sets in that stage).
if(TVSIM_TSAN)
  set(_tvsim_client_timeout 3600)
else()
  set(_tvsim_client_timeout 900)
endif()
foreach(t ${_tvsim_client_tests})
  add_test(NAME client.${t}
           COMMAND ${TVSIM_SERVE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${t}.py
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(client.${t} PROPERTIES LABELS "server;client"
                       TIMEOUT ${_tvsim_client_timeout})
endforeach()
add_test(NAME client.test_install
         COMMAND ${TVSIM_SERVE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/test_install.py
                 --python ${TVSIM_SERVE_PYTHON}
         WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
set_tests_properties(client.test_install PROPERTIES LABELS "client" TIMEOUT 300)
