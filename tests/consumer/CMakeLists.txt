# A program that uses an installed voxfuse through its CMake package (tests/consumer/run.cmake
# builds it against a `cmake --install` tree; consumer.pkgconfig builds main.cpp with pkg-config).
cmake_minimum_required(VERSION 3.21)
project(voxfuse_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)

find_package(voxfuse 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE voxfuse::voxfuse)
if(VOXFUSE_CONSUMER_EXTRA)
  target_sources(consumer PRIVATE ${VOXFUSE_CONSUMER_EXTRA})
endif()
