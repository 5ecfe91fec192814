# photoinj::surrogate: the CNN (Eigen), trainer, datasets, model files and ONNX export.
# Depends on neither physics nor scans: it reads the dataset files directly.
# ONNX export uses the ONNX project's protobuf messages from Debian's libonnx-dev (target onnx_proto), which needs
# protobuf::libprotobuf from CMake's FindProtobuf (libprotobuf-dev).
find_package(Protobuf REQUIRED)
find_package(ONNX REQUIRED)
file(GLOB PHOTOINJ_SURROGATE_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(photoinj_surrogate ${PHOTOINJ_SURROGATE_SOURCES})
add_library(photoinj::surrogate ALIAS photoinj_surrogate)
target_include_directories(photoinj_surrogate PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
target_link_libraries(photoinj_surrogate
  PUBLIC photoinj::common Eigen3::Eigen OpenMP::OpenMP_CXX
  PRIVATE photoinj::options onnx_proto)
# The network parallelizes over fixed slices of the batch itself (deterministic for any thread count); Eigen's own
# OpenMP splitting of a matrix product would depend on the thread count and costs more than it gains on these small
# products. (No other library of photoinj instantiates Eigen's dense products, so the definition cannot disagree
# with another translation unit's copy of them.)
target_compile_definitions(photoinj_surrogate PRIVATE EIGEN_DONT_PARALLELIZE)
