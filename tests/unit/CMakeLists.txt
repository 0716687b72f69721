# C unit tests, one executable per tests/unit/test_*.c, all labelled unit. Those
# that check the model against closed forms, the papers or the energy balance
# are labelled physics as well (CONTRIBUTING.md says which and why).
set(TVSIM_PHYSICS_TESTS test_controller test_driveline test_energy test_manoeuvres test_motor test_trim
    test_single_track test_tir test_tire)
file(GLOB TVSIM_UNIT_TESTS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/test_*.c)
foreach(src ${TVSIM_UNIT_TESTS})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/core/src ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PRIVATE tvsim_core Threads::Threads)
  target_compile_definitions(${name} PRIVATE TVSIM_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                                             TVSIM_PROJECT_VERSION="${PROJECT_VERSION}")
  if(name STREQUAL "test_format_double") # the CSV writer lives in the tvsim binary
    target_sources(${name} PRIVATE ${PROJECT_SOURCE_DIR}/server/out_csv.c)
    target_include_directories(${name} PRIVATE ${PROJECT_SOURCE_DIR}/server)
    target_link_libraries(${name} PRIVATE cjson m)
  endif()
  if(name STREQUAL "test_kpi_stream") # reads the KPI JSON back
    target_link_libraries(${name} PRIVATE cjson m)
  endif()
  add_test(NAME ${name} COMMAND ${name})
  if(name IN_LIST TVSIM_PHYSICS_TESTS)
    set_tests_properties(${name} PROPERTIES LABELS "unit;physics")
  else()
    set_tests_properties(${name} PROPERTIES LABELS "unit")
  endif()
endforeach()
