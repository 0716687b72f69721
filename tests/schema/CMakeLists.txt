# The scenario JSON Schema against Debian's python3-jsonschema.
add_test(NAME schema.scenario
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_schema.py
                 --tvsim $<TARGET_FILE:tvsim> --source ${PROJECT_SOURCE_DIR})
set_tests_properties(schema.scenario PROPERTIES LABELS "unit")
