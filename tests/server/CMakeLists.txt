# Integration tests of `tvsim serve`: each runs the real server on a free loopback
# port with a real WebSocket client (Debian's python3-websockets, run by
# /usr/bin/python3). In a -DTVSIM_SANITIZE=ON build the same tests check that the
# server exits clean under ASan/UBSan (the harness fails on any sanitizer report).
#
# server.pg.*: the same tests with the PostgreSQL job store (a private cluster per
# test, pgcluster.py), and the fault tests of a shared store (test_pg_*). They skip
# (exit 77) when the build has no PostgreSQL store (no libpq at configure time).
set(TVSIM_SERVE_PYTHON /usr/bin/python3 CACHE FILEPATH "Python with python3-websockets")
# ThreadSanitizer runs the server several times slower (tests/run-all.sh scales
# the harness's wait bounds by TVSIM_TEST_TIME_SCALE in that stage).
if(TVSIM_TSAN)
  set(_tvsim_serve_timeout 1500)
else()
  set(_tvsim_serve_timeout 300)
endif()
set(_tvsim_serve_tests
  test_sessions
  test_concurrency
  test_bad_input
  test_slow_client
  test_batches
  test_static
  test_options
  test_fields
  test_labels
  test_results_formats
  test_schema
  test_designs)
# Issue 11: budgets, strict protocols, cross-site checks, access control.
list(APPEND _tvsim_serve_tests test_budgets test_csv test_big_sweeps test_strict test_step_budget
     test_tls test_store_integrity test_auth test_quotas test_limits test_key_revoke
     test_ws_mask test_big_bodies test_worker_quota)
# Issue 9: a scenario's tyre curves (POST /api/v1/tyres/curves), the validation
# report served (POST/GET /api/v1/report).
list(APPEND _tvsim_serve_tests test_tyre_curves test_report)
# Issue 12: the API documents are served.
list(APPEND _tvsim_serve_tests test_api_docs)
# Issue 14: `tvsim sweep` gives the rows of the same REST batch; the documentation
# served at /docs/NAME.md.
list(APPEND _tvsim_serve_tests test_cli_sweep test_docs)
# Issue 15: a batch's progress from an index (schema 4), and its migration.
list(APPEND _tvsim_serve_tests test_store_progress)
# Issue 15: binary frames (subscribe "encoding").
list(APPEND _tvsim_serve_tests test_binary_frames)
# Issue 15: every number the server writes reads back as the same double.
list(APPEND _tvsim_serve_tests test_numbers)
# Live messages in the simulation's order: finished after the last frame, a
# step's ack after its frames with the time it reached.
list(APPEND _tvsim_serve_tests test_live_order)
# Issue 15: live sessions of one document share its parsed scenario.
list(APPEND _tvsim_serve_tests test_shared_scenario)
# An unknown preset or a bad override: the error's path is a field the client sent.
list(APPEND _tvsim_serve_tests test_preset_errors)
# Every server test runs against both job store backends: server.NAME with SQLite
# (the default) and server.pg.NAME with PostgreSQL. A new test is on both unless it
# is listed here as SQLite-only, with the reason in a comment.
set(_tvsim_serve_sqlite_only
  # Live sessions and the scenario schema only: they never create a batch or a run,
  # and no session path opens the store, so a second backend adds minutes of suite
  # time and no coverage (each passed with --store postgresql when this was written).
  test_concurrency
  test_slow_client
  test_labels
  test_schema
  test_step_budget
  # The order of a live session's messages: no store is involved.
  test_live_order
  # Live sessions only: the scenario cache of creates, no store involved.
  test_shared_scenario
  # Framing on the socket: no store is involved.
  test_ws_mask
  # POST /validate and /runs bodies on the workers: REST runs are not stored.
  test_big_bodies
  test_preset_errors
  # The damaged SQLite file's test: it makes its own SQLite stores whatever the
  # backend option says.
  test_store_integrity
  # `tvsim sweep` has no store; its REST side is the batch path that test_batches
  # covers on both backends.
  test_cli_sweep
  # Compiled-in documents: no store is involved.
  test_docs)
# Issue 15: freed heap memory returned to the system (--heap-trim); sanitizer
# builds have their own allocator, which the test is told of.
list(APPEND _tvsim_serve_tests test_heap_trim)
list(APPEND _tvsim_serve_sqlite_only
  # The server's heap: no store is involved.
  test_heap_trim)
set(_tvsim_serve_pg_tests ${_tvsim_serve_tests})
list(REMOVE_ITEM _tvsim_serve_pg_tests ${_tvsim_serve_sqlite_only})
foreach(t ${_tvsim_serve_tests})
  add_test(NAME server.${t}
           COMMAND ${TVSIM_SERVE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${t}.py
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(server.${t} PROPERTIES LABELS "server" TIMEOUT ${_tvsim_serve_timeout})
endforeach()
if(TVSIM_SANITIZE OR TVSIM_TSAN)
  set_tests_properties(server.test_heap_trim PROPERTIES ENVIRONMENT TVSIM_SANITIZED=1)
endif()
foreach(t ${_tvsim_serve_pg_tests})
  add_test(NAME server.pg.${t}
           COMMAND ${TVSIM_SERVE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${t}.py
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --store postgresql
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(server.pg.${t} PROPERTIES LABELS "server;pg"
                       TIMEOUT ${_tvsim_serve_timeout} SKIP_RETURN_CODE 77)
endforeach()
foreach(t test_pg_faults test_pg_nodes)
  add_test(NAME server.pg.${t}
           COMMAND ${TVSIM_SERVE_PYTHON} ${CMAKE_CURRENT_SOURCE_DIR}/${t}.py
                   --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR}
                   --store postgresql
           WORKING_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
  set_tests_properties(server.pg.${t} PROPERTIES LABELS "server;pg" TIMEOUT 600
                       SKIP_RETURN_CODE 77)
endforeach()
