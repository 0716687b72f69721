# Magic Formula tyres from .tir files (label tyre, and physics): `tvsim tire`
# against an independent evaluation of the published equations, and the
# properties of a fit.
find_package(Python3 REQUIRED COMPONENTS Interpreter)
add_test(NAME tyre_mf_reference
         COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/mf_reference.py
                 $<TARGET_FILE:tvsim> ${PROJECT_SOURCE_DIR})
set_tests_properties(tyre_mf_reference PROPERTIES LABELS "tyre;physics")
