# The code version recorded in every output file: the project version plus `git describe --dirty` when available.
# It is taken at BUILD time (target photoinj_version runs cmake/PhotoinjVersionWrite.cmake on every build), not at
# configure time, so a binary never records a commit older than the one it was built from; version.cpp is rewritten
# only when the string changes, so an unchanged tree recompiles nothing.
find_package(Git QUIET)
function(photoinj_add_version_target out_cpp)
  add_custom_target(photoinj_version
    COMMAND ${CMAKE_COMMAND} -DPROJECT_VERSION=${PROJECT_VERSION} -DGIT_EXECUTABLE=${GIT_EXECUTABLE}
            -DSOURCE_DIR=${CMAKE_SOURCE_DIR} -DTEMPLATE=${CMAKE_SOURCE_DIR}/common/src/version.cpp.in
            -DOUTPUT=${out_cpp} -P ${CMAKE_SOURCE_DIR}/cmake/PhotoinjVersionWrite.cmake
    BYPRODUCTS ${out_cpp}
    COMMENT "photoinj version"
    VERBATIM)
endfunction()
