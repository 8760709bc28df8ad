cmake_minimum_required(VERSION 3.18)
project(semnav VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(SEMNAV_BUILD_TESTS "Build the GoogleTest unit tests" ON)
option(SEMNAV_BUILD_PYTHON "Build the nanobind module semnav._core" OFF)
set(SEMNAV_SANITIZE "" CACHE STRING "Build with -fsanitize=<value> (address or thread)")

if(SEMNAV_SANITIZE)
  add_compile_options(-fsanitize=${SEMNAV_SANITIZE} -fno-omit-frame-pointer -g)
  add_link_options(-fsanitize=${SEMNAV_SANITIZE})
endif()
add_compile_options(-Wall -Wextra -Wno-unused-parameter)
# Portable by default: x86-64 builds target x86-64-v2 (SSE4.2 and POPCNT, every x86-64 CPU
# since 2009), which the ORB extractor's SIMD (OpenCV's universal intrinsics) and the Hamming
# distances need to be fast; without POPCNT GCC turns every __builtin_popcountll into a libgcc
# call (4.7 % of a redkitchen run's samples). ARMv8 (Jetson, Raspberry Pi) has NEON and its own
# popcount in the baseline. SEMNAV_NATIVE tunes the feature module for the building machine
# only: elsewhere -march=native could enable AVX, which changes Eigen's alignment against the
# system's Ceres.
option(SEMNAV_NATIVE "Build the feature module for this machine's CPU (-march=native)" OFF)
if(CMAKE_SYSTEM_PROCESSOR MATCHES "x86_64|AMD64")
  include(CheckCXXCompilerFlag)
  check_cxx_compiler_flag(-march=x86-64-v2 SEMNAV_HAS_X86_64_V2)
  if(SEMNAV_HAS_X86_64_V2)
    add_compile_options(-march=x86-64-v2)
  else()
    add_compile_options(-mpopcnt)
  endif()
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV 4 REQUIRED COMPONENTS core imgproc imgcodecs features2d calib3d)
find_package(Threads REQUIRED)
find_package(Ceres 2 REQUIRED)
find_package(JPEG REQUIRED)
find_package(ZLIB REQUIRED)
find_package(octomap REQUIRED)

if(SEMNAV_BUILD_TESTS)
  enable_testing()
endif()
add_subdirectory(cpp)

if(SEMNAV_BUILD_PYTHON)
  add_subdirectory(python/bindings)
endif()

if(SEMNAV_BUILD_PYTHON)
  install(DIRECTORY configs/ DESTINATION semnav/configs)
  install(FILES models/enets_camvid.onnx models/orb_vocabulary.bin DESTINATION semnav/models)
endif()
