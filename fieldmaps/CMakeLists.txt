# photoinj::fieldmaps: field sources (RF cavities, solenoids), field-map I/O, beamlines. Depends on common only.
file(GLOB PHOTOINJ_FIELDMAPS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(photoinj_fieldmaps ${PHOTOINJ_FIELDMAPS_SOURCES})
add_library(photoinj::fieldmaps ALIAS photoinj_fieldmaps)
target_include_directories(photoinj_fieldmaps PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_compile_definitions(photoinj_fieldmaps PRIVATE PHOTOINJ_BEAMLINE_DIR="${PROJECT_SOURCE_DIR}/beamlines")
target_link_libraries(photoinj_fieldmaps PUBLIC photoinj::common Eigen3::Eigen PRIVATE photoinj::options)
