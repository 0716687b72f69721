# Load benchmark of `tvsim serve` (prints figures, asserts nothing):
#   bench/load/run.py --tvsim $<TARGET_FILE:tvsim> --loadgen $<TARGET_FILE:tvsim_loadgen>
# Include with add_subdirectory(load) from bench/CMakeLists.txt.
add_executable(tvsim_loadgen loadgen.c)
target_link_libraries(tvsim_loadgen PRIVATE websockets_shared m)
# Heap of a live core session (bench/load/README.md): tvsim_memcore --sessions N
add_executable(tvsim_memcore memcore.c)
target_link_libraries(tvsim_memcore PRIVATE tvsim_core)
