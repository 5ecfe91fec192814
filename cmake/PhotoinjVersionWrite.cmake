# Script mode (cmake -P): writes OUTPUT from TEMPLATE with PHOTOINJ_VERSION_STRING = PROJECT_VERSION[+describe].
# "-dirty" marks a tree whose tracked files differ from the commit, outside data/ and models/: the datasets and
# models kept in git are outputs (a scan rewrites its snapshot as it runs), not the code.
set(describe "")
if(GIT_EXECUTABLE AND EXISTS ${SOURCE_DIR}/.git)
  execute_process(COMMAND ${GIT_EXECUTABLE} describe --always --tags
                  WORKING_DIRECTORY ${SOURCE_DIR}
                  OUTPUT_VARIABLE describe OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET)
  if(describe)
    execute_process(COMMAND ${GIT_EXECUTABLE} diff-index --quiet HEAD -- . ":(exclude)data" ":(exclude)models"
                    WORKING_DIRECTORY ${SOURCE_DIR} RESULT_VARIABLE code_changed ERROR_QUIET)
    if(NOT code_changed EQUAL 0)
      set(describe "${describe}-dirty")
    endif()
  endif()
endif()
if(describe)
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}+${describe}")
else()
  set(PHOTOINJ_VERSION_STRING "${PROJECT_VERSION}")
endif()
configure_file(${TEMPLATE} ${OUTPUT}.tmp @ONLY)
file(COPY_FILE ${OUTPUT}.tmp ${OUTPUT} ONLY_IF_DIFFERENT)
file(REMOVE ${OUTPUT}.tmp)
