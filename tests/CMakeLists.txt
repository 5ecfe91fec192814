# GoogleTest suites, one folder per subsystem, registered with ctest and labelled by subsystem (and `slow`).
include(GoogleTest)

set(PHOTOINJ_SHARED_DIR "${PROJECT_SOURCE_DIR}/../shared" CACHE PATH "Reference material (../shared); tests skip without it")
set(PHOTOINJ_TEST_ENV
  "PHOTOINJ_SHARED_DIR=${PHOTOINJ_SHARED_DIR}"
  "PHOTOINJ_SOURCE_DIR=${PROJECT_SOURCE_DIR}"
  "PHOTOINJ_EXE=$<TARGET_FILE:photoinj>"
  "OMP_NUM_THREADS=2")

# photoinj_add_test(NAME <target> SOURCES ... LIBS ... LABELS ... [TIMEOUT s] [NEEDS_EXE])
# NEEDS_EXE: the test runs the `photoinj` executable (found through $PHOTOINJ_EXE), so build it first.
function(photoinj_add_test)
  cmake_parse_arguments(T "NEEDS_EXE" "NAME;TIMEOUT" "SOURCES;LIBS;LABELS" ${ARGN})
  add_executable(${T_NAME} ${T_SOURCES})
  target_link_libraries(${T_NAME} PRIVATE ${T_LIBS} GTest::gtest GTest::gtest_main photoinj::options)
  target_include_directories(${T_NAME} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/../common)
  if(T_NEEDS_EXE)
    add_dependencies(${T_NAME} photoinj)
  endif()
  if(NOT T_TIMEOUT)
    set(T_TIMEOUT 600)
  endif()
  gtest_discover_tests(${T_NAME}
    DISCOVERY_TIMEOUT 60
    PROPERTIES LABELS "${T_LABELS}" ENVIRONMENT "${PHOTOINJ_TEST_ENV}" TIMEOUT ${T_TIMEOUT})
endfunction()

foreach(area common fieldmaps physics spacecharge scans surrogate tools)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/CMakeLists.txt)
    add_subdirectory(${area})
  endif()
endforeach()
