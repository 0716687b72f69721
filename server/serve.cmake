# tvsim serve: libwebsockets (one port: dashboard, WebSocket tvsim.v1, REST), the
# SQLite job store, and the PostgreSQL job store when libpq is found (pkg-config
# libpq; Debian's libpq-dev). Included from server/CMakeLists.txt.
find_package(SQLite3 REQUIRED)
# libcrypto (Debian's libssl-dev): SHA-256 of API keys (docs/security.md); libssl:
# SSL_get_fd in serve_wsmask.c (the mask check of client frames over TLS); libdl:
# dlsym(RTLD_NEXT) there.
find_package(OpenSSL REQUIRED COMPONENTS Crypto SSL)
target_link_libraries(tvsim PRIVATE websockets_shared SQLite::SQLite3 OpenSSL::Crypto OpenSSL::SSL
                                    ${CMAKE_DL_LIBS})
target_compile_definitions(tvsim PRIVATE TVSIM_HAVE_SERVER=1)
option(TVSIM_WITH_PG "Build the PostgreSQL job store when libpq is found" ON)
set(TVSIM_HAVE_LIBPQ OFF)
if(TVSIM_WITH_PG)
  find_package(PkgConfig QUIET)
  if(PkgConfig_FOUND)
    pkg_check_modules(TVSIM_LIBPQ QUIET IMPORTED_TARGET libpq)
  endif()
  if(TVSIM_LIBPQ_FOUND)
    set(TVSIM_HAVE_LIBPQ ON)
    target_link_libraries(tvsim PRIVATE PkgConfig::TVSIM_LIBPQ)
    target_compile_definitions(tvsim PRIVATE TVSIM_HAVE_LIBPQ=1)
  else()
    message(STATUS "libpq not found: tvsim serve builds without the PostgreSQL job store")
  endif()
endif()
set(TVSIM_HAVE_LIBPQ ${TVSIM_HAVE_LIBPQ} PARENT_SCOPE)
# Fallback locations for web/ and scenarios/ when the binary runs outside the tree.
target_compile_definitions(tvsim PRIVATE TVSIM_SERVE_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
# The API documents (docs/api/, docs/rest.md "Machine-readable documents") are
# compiled in and served at /api/v1/openapi.json and /api/v1/asyncapi.json.
foreach(_doc openapi asyncapi)
  set(_out ${CMAKE_CURRENT_BINARY_DIR}/api_${_doc}.c)
  add_custom_command(OUTPUT ${_out}
    COMMAND ${CMAKE_COMMAND} -DIN=${PROJECT_SOURCE_DIR}/docs/api/${_doc}.json -DOUT=${_out}
            -DNAME=tvsim__api_${_doc} -P ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    DEPENDS ${PROJECT_SOURCE_DIR}/docs/api/${_doc}.json ${PROJECT_SOURCE_DIR}/cmake/embed.cmake
    COMMENT "Embedding docs/api/${_doc}.json" VERBATIM)
  target_sources(tvsim PRIVATE ${_out})
endforeach()
