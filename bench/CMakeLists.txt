# Benchmarks (Google Benchmark where it fits). Figures go to docs/performance.md; never timed assertions in tests.
find_package(benchmark QUIET)
file(GLOB PHOTOINJ_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench_*.cpp)
foreach(src ${PHOTOINJ_BENCH_SOURCES})
  get_filename_component(name ${src} NAME_WE)
  add_executable(${name} ${src})
  target_link_libraries(${name} PRIVATE photoinj::fieldmaps photoinj::physics photoinj::scans photoinj::surrogate
                        photoinj::options)
  if(benchmark_FOUND)
    target_link_libraries(${name} PRIVATE benchmark::benchmark)
  endif()
endforeach()
