# Script mode (cmake -P): writes OUTPUT from TEMPLATE with PHOTOINJ_VERSION_STRING = PROJECT_VERSION[+describe].
set(describe "")
if(GIT_EXECUTABLE AND EXISTS ${SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --dirty --tags
                  WORKING_DIRECTORY ${SOURCE_DIR}
                  OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
endif()
if(describe)
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}+${describe}")
else()
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}")
endif()
configure_file(${TEMPLATE} ${OUTPUT}.tmp @ONLY)
file(COPY_FILE ${OUTPUT}.tmp ${OUTPUT} ONLY_IF_DIFFERENT)
file(REMOVE ${OUTPUT}.tmp)
