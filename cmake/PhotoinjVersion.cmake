# The code version recorded in every output file: the project version plus `git describe` when available.
set(PHOTOINJ_GIT_DESCRIBE "")
find_package(Git QUIET)
if(GIT_FOUND AND EXISTS ${CMAKE_SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --tags
                  WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}
                  OUTPUT_VARIABLE PHOTOINJ_GIT_DESCRIBE OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
if(PHOTOINJ_GIT_DESCRIBE)
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}+${PHOTOINJ_GIT_DESCRIBE}")
else()
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}")
endif()
