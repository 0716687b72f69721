# tvsim serve: libwebsockets (one port: dashboard, WebSocket tvsim.v1, REST), the
# SQLite job store, and the PostgreSQL job store when libpq is found (pkg-config
# libpq; Debian's libpq-dev). Included from server/CMakeLists.txt.
find_package(SQLite3 REQUIRED)
target_link_libraries(tvsim PRIVATE websockets_shared SQLite::SQLite3)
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
