cmake_minimum_required(VERSION 3.25)
project(tvsim VERSION 0.1.0 LANGUAGES C)

set(CMAKE_C_STANDARD 17)
set(CMAKE_C_STANDARD_REQUIRED ON)
set(CMAKE_C_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()

option(TVSIM_WERROR "Treat compiler warnings as errors (CI turns this on)" OFF)
option(TVSIM_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(TVSIM_TSAN "Build with ThreadSanitizer (the server and the thread test)" OFF)
option(TVSIM_FUZZ "Build the libFuzzer harnesses (tests/fuzz; clang only, ASan and UBSan)" OFF)
if(TVSIM_TSAN AND TVSIM_SANITIZE)
  # ASan and TSan cannot share one process: use two build trees.
  message(FATAL_ERROR "TVSIM_TSAN and TVSIM_SANITIZE exclude each other: configure separate builds")
endif()

add_compile_options(-Wall -Wextra -Wshadow -Wstrict-prototypes -Wmissing-prototypes
                    -Wno-unused-parameter -D_POSIX_C_SOURCE=200809L)
if(TVSIM_WERROR)
  add_compile_options(-Werror)
endif()
if(TVSIM_SANITIZE)
  add_compile_options(-fsanitize=address,undefined -fno-sanitize-recover=undefined
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TVSIM_FUZZ)
  if(NOT CMAKE_C_COMPILER_ID MATCHES "Clang")
    message(FATAL_ERROR "TVSIM_FUZZ needs clang (libFuzzer): configure with -DCMAKE_C_COMPILER=clang")
  endif()
  # Coverage for libFuzzer in every library; the harnesses add -fsanitize=fuzzer.
  add_compile_options(-fsanitize=fuzzer-no-link,address,undefined
                      -fno-sanitize-recover=undefined -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,undefined)
endif()
if(TVSIM_TSAN)
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer)
  add_link_options(-fsanitize=thread)
endif()

find_package(SUNDIALS 6 REQUIRED COMPONENTS cvode nvecserial sunmatrixdense sunlinsoldense)
find_package(cJSON REQUIRED)
find_package(libwebsockets REQUIRED)
find_package(Threads REQUIRED)

enable_testing()

add_subdirectory(core)
add_subdirectory(server)
add_subdirectory(fmu)
add_subdirectory(tests)
add_subdirectory(bench)
