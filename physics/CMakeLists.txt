# photoinj::physics: cathode emission, laser densities, tracker (SUNDIALS), space charge (FFTW3), diagnostics,
# openPMD particle files. Depends on fieldmaps.
file(GLOB PHOTOINJ_PHYSICS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(photoinj_physics ${PHOTOINJ_PHYSICS_SOURCES})
add_library(photoinj::physics ALIAS photoinj_physics)
# The integrator's linear combination must round as SUNDIALS' own (photoinj/physics/detail/linear_combination.hpp).
set_source_files_properties(${CMAKE_CURRENT_SOURCE_DIR}/src/linear_combination.cpp PROPERTIES
  COMPILE_OPTIONS "-ffp-contract=off")
target_include_directories(photoinj_physics PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(photoinj_physics
  PUBLIC photoinj::fieldmaps photoinj::common Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE photoinj::options SUNDIALS::arkode SUNDIALS::cvode SUNDIALS::nvecserial photoinj::fftw3
          opencv_core opencv_imgproc opencv_imgcodecs)
