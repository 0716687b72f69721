add_test(NAME cli_end_to_end
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/run_cli.sh $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_end_to_end PROPERTIES LABELS "cli")
# CSV options and MAT-files, read back with scipy / h5py (Debian's python3-scipy
# and python3-h5py, so /usr/bin/python3).
add_test(NAME cli_outputs
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_outputs.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR} ${TVSIM_HAVE_MATIO})
set_tests_properties(cli_outputs PROPERTIES LABELS "cli" SKIP_RETURN_CODE 77 TIMEOUT 300)
# `tvsim report`: valid, self-contained HTML, one section per case with its
# pass mark, figures equal to direct runs (docs/report.md).
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME cli_report
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_report.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_report PROPERTIES LABELS "cli;physics" TIMEOUT 600)
# Tracking and control-effort KPIs recomputed from a run's CSV; KPIs that cannot
# be computed are null with a reason (docs/kpi.md).
add_test(NAME cli_kpi
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_kpi.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_kpi PROPERTIES LABELS "cli" TIMEOUT 600)
# Every command's --help, --opt=value, unknown options, validate's error list,
# presets --text, progress on a pty (docs/cli.md).
add_test(NAME cli_options
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_cli.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_options PROPERTIES LABELS "cli" TIMEOUT 900)
# Tyre curves and KPIs read back as the doubles computed (docs/outputs.md
# "Numbers").
add_test(NAME cli_numbers
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/test_numbers.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(cli_numbers PROPERTIES LABELS "cli" TIMEOUT 300)
# tvsim loads only the core's libraries and hands the server's commands and
# MAT-files to tvsim-full (server/CMakeLists.txt, docs/cli.md "Two binaries").
add_test(NAME cli_two_binaries
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/test_two_binaries.sh $<TARGET_FILE:tvsim>
                 ${PROJECT_SOURCE_DIR} ${TVSIM_WITH_SERVER})
set_tests_properties(cli_two_binaries PROPERTIES LABELS "cli" TIMEOUT 120)
