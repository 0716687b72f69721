# libtvsim: physics, driveline network, integration and the scenario format.
# No sockets and no threads in here.
# tvsim/version.h: the project version as macros (tvsim.h includes it).
configure_file(${CMAKE_CURRENT_SOURCE_DIR}/include/tvsim/version.h.in
               ${CMAKE_CURRENT_BINARY_DIR}/include/tvsim/version.h @ONLY)
file(GLOB TVSIM_CORE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.c)
add_library(tvsim_core STATIC ${TVSIM_CORE_SOURCES})
target_include_directories(tvsim_core
  PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include ${CMAKE_CURRENT_BINARY_DIR}/include
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(tvsim_core
  PUBLIC SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
         SUNDIALS::sunmatrixdense_shared SUNDIALS::sunlinsoldense_shared
         cjson m)
