# photoinj::common: errors, version, TOML config reading, units, HDF5 helpers, checked atomic outputs. No physics.
photoinj_add_version_target(${CMAKE_CURRENT_BINARY_DIR}/version.cpp)
add_library(photoinj_common
  src/config.cpp
  src/units.cpp
  src/h5.cpp
  src/output.cpp
  ${CMAKE_CURRENT_BINARY_DIR}/version.cpp)
add_library(photoinj::common ALIAS photoinj_common)
add_dependencies(photoinj_common photoinj_version)
target_include_directories(photoinj_common PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(photoinj_common
  PUBLIC tomlplusplus::tomlplusplus hdf5::hdf5 nlohmann_json::nlohmann_json
  PRIVATE photoinj::options)
