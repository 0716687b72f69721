# `tvsim fmu`: the FMU is unpacked, its modelDescription checked, and run by a
# small FMI 2.0 host written in C (dlopen), against `tvsim run`.
add_executable(fmi_host fmi_host.c)
target_include_directories(fmi_host PRIVATE ${PROJECT_SOURCE_DIR}/fmu)
target_link_libraries(fmi_host PRIVATE ${CMAKE_DL_LIBS} m)
add_test(NAME fmu_export
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_fmu.py
                 $<TARGET_FILE:tvsim> $<TARGET_FILE:fmi_host> ${PROJECT_SOURCE_DIR})
set_tests_properties(fmu_export PROPERTIES LABELS "cli" TIMEOUT 600)
