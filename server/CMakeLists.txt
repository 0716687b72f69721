# Two binaries from these sources (docs/cli.md "Two binaries"). tvsim-full has
# every command and every library: the libwebsockets server (serve_*.c, whose
# libraries serve.cmake adds), SQLite, OpenSSL, libpq, libmatio: 46 shared
# objects, ~10 ms of loading before main. tvsim has the CLI's commands with the
# core's libraries only (a `tvsim run` starts in ~1 ms) and runs tvsim-full
# beside it, same arguments, for serve, worker, sweep, keys and --format mat.
option(TVSIM_BUILD_SERVER "Build tvsim serve (libwebsockets, SQLite)" ON)
set(TVSIM_WITH_SERVER OFF PARENT_SCOPE)
set(TVSIM_WITH_SERVER OFF)
if(TVSIM_BUILD_SERVER AND EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/serve.cmake)
  set(TVSIM_WITH_SERVER ON)
  set(TVSIM_WITH_SERVER ON PARENT_SCOPE)
endif()
file(GLOB TVSIM_CLI_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/main.c
     ${CMAKE_CURRENT_SOURCE_DIR}/out_*.c ${CMAKE_CURRENT_SOURCE_DIR}/cmd_*.c)
add_executable(tvsim ${TVSIM_CLI_SOURCES})
set(TVSIM_BINARIES tvsim)
if(TVSIM_WITH_SERVER)
  file(GLOB TVSIM_SERVER_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
  add_executable(tvsim_full ${TVSIM_SERVER_SOURCES})
  set_target_properties(tvsim_full PROPERTIES OUTPUT_NAME tvsim-full)
  list(APPEND TVSIM_BINARIES tvsim_full)
  # Building tvsim builds the binary it hands the server's commands to.
  add_dependencies(tvsim tvsim_full)
  target_compile_definitions(tvsim PRIVATE TVSIM_FULL_EXE="tvsim-full")
endif()
set(TVSIM_BINARIES ${TVSIM_BINARIES} PARENT_SCOPE)
foreach(_bin ${TVSIM_BINARIES})
  target_include_directories(${_bin} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/fmu)
  target_link_libraries(${_bin} PRIVATE tvsim_core cjson Threads::Threads)
endforeach()
if(TVSIM_WITH_SERVER)
  include(${CMAKE_CURRENT_SOURCE_DIR}/serve.cmake)
endif()
# The binary that writes MAT-files: tvsim-full when there is one.
list(GET TVSIM_BINARIES -1 _mat_bin)

# MAT-files (docs/outputs.md): Debian's libmatio-dev. Without it the build still
# works; `--format mat` and `?format=mat` then answer that MAT output is left out.
option(TVSIM_WITH_MATIO "MAT-file output with libmatio, when it is found" ON)
set(TVSIM_HAVE_MATIO OFF)
if(TVSIM_WITH_MATIO)
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(MATIO QUIET IMPORTED_TARGET matio)
  endif()
  if(MATIO_FOUND)
    set(TVSIM_HAVE_MATIO ON)
    target_link_libraries(${_mat_bin} PRIVATE PkgConfig::MATIO)
    target_compile_definitions(${_mat_bin} PRIVATE TVSIM_HAVE_MATIO=1)
  endif()
endif()
if(NOT TVSIM_HAVE_MATIO)
  message(STATUS "libmatio not found: MAT-file output is left out (install libmatio-dev)")
endif()
set(TVSIM_HAVE_MATIO ${TVSIM_HAVE_MATIO} PARENT_SCOPE)

# The fuzz harnesses (tests/fuzz) call the server's handlers in-process: the same
# sources as tvsim without main.c, with the same definitions and libraries.
if(TVSIM_FUZZ AND TVSIM_WITH_SERVER)
  get_target_property(_tvsim_srcs tvsim_full SOURCES)
  list(FILTER _tvsim_srcs EXCLUDE REGEX "/main\\.c$")
  add_library(tvsim_serve_lib STATIC EXCLUDE_FROM_ALL ${_tvsim_srcs})
  get_target_property(_tvsim_libs tvsim_full LINK_LIBRARIES)
  get_target_property(_tvsim_defs tvsim_full COMPILE_DEFINITIONS)
  target_compile_definitions(tvsim_serve_lib PRIVATE ${_tvsim_defs})
  target_include_directories(tvsim_serve_lib PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                                                    ${PROJECT_SOURCE_DIR}/fmu)
  target_link_libraries(tvsim_serve_lib PUBLIC ${_tvsim_libs})
endif()
