# All third-party dependencies, found once, as imported targets. Debian 12 packages (tools/setup.sh).
find_package(Eigen3 3.4 REQUIRED NO_MODULE)                      # Eigen3::Eigen
find_package(SUNDIALS REQUIRED COMPONENTS arkode cvode nvecserial) # SUNDIALS::arkode, ...
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs dnn)
find_package(HDF5 REQUIRED COMPONENTS C)                          # hdf5::hdf5
find_package(OpenMP REQUIRED COMPONENTS CXX)                      # OpenMP::OpenMP_CXX
find_package(CLI11 REQUIRED)                                      # CLI11::CLI11
find_package(tomlplusplus REQUIRED)                               # tomlplusplus::tomlplusplus
find_package(nlohmann_json 3 REQUIRED)                            # nlohmann_json::nlohmann_json
find_package(Threads REQUIRED)

# Debian's FFTW3 CMake config is incomplete: take fftw3 from pkg-config and fftw3_omp by name.
find_package(PkgConfig REQUIRED)
pkg_check_modules(FFTW3 REQUIRED IMPORTED_TARGET fftw3)
find_library(PHOTOINJ_FFTW3_OMP_LIBRARY NAMES fftw3_omp REQUIRED)
if(NOT TARGET photoinj_fftw3)
  add_library(photoinj_fftw3 INTERFACE)
  target_link_libraries(photoinj_fftw3 INTERFACE ${PHOTOINJ_FFTW3_OMP_LIBRARY} PkgConfig::FFTW3 OpenMP::OpenMP_CXX)
  add_library(photoinj::fftw3 ALIAS photoinj_fftw3)
endif()

if(PHOTOINJ_ENABLE_MPI)
  find_package(MPI REQUIRED COMPONENTS C)                          # MPI::MPI_C
endif()
if(PHOTOINJ_BUILD_TESTS)
  find_package(GTest REQUIRED)                                     # GTest::gtest, GTest::gtest_main
endif()
