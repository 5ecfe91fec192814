# Project-wide compile options, applied to photoinj's own targets through photoinj::options.
add_library(photoinj_options INTERFACE)
add_library(photoinj::options ALIAS photoinj_options)
target_compile_options(photoinj_options INTERFACE
  $<$<CXX_COMPILER_ID:GNU,Clang>:-Wall -Wextra -Wpedantic -Wno-psabi>)
if(PHOTOINJ_NATIVE)
  target_compile_options(photoinj_options INTERFACE -march=native)
endif()
if(PHOTOINJ_SANITIZE)
  target_compile_options(photoinj_options INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer -fno-sanitize-recover=undefined)
  target_link_options(photoinj_options INTERFACE -fsanitize=address,undefined)
endif()
