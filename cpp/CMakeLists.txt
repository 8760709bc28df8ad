# One static library per module; target_link_libraries encodes the allowed dependency
# direction of docs/ARCHITECTURE.md (arrows point down only).
function(semnav_module name)
  cmake_parse_arguments(ARG "" "" "DEPS" ${ARGN})
  file(GLOB sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/${name}/*.cpp)
  add_library(semnav_${name} STATIC ${sources})
  target_include_directories(semnav_${name} PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include)
  target_link_libraries(semnav_${name} PUBLIC ${ARG_DEPS})
  add_library(semnav::${name} ALIAS semnav_${name})
endfunction()

semnav_module(core DEPS Eigen3::Eigen Threads::Threads)
semnav_module(camera DEPS semnav::core opencv_core opencv_calib3d)
semnav_module(features DEPS semnav::core semnav::camera opencv_core opencv_imgproc opencv_features2d)
if(SEMNAV_NATIVE)
  target_compile_options(semnav_features PRIVATE -march=native)
endif()
# OpenCV rounds the rotated test points' two products separately; a fused multiply-add (GCC
# contracts by default where the CPU has FMA: native builds, aarch64) would move points that
# land on a half pixel, and the descriptors would no longer be OpenCV's.
set_source_files_properties(src/features/orb_descriptor.cpp PROPERTIES COMPILE_OPTIONS -ffp-contract=off)
semnav_module(geometry DEPS semnav::core)
semnav_module(semantics DEPS semnav::core semnav::camera opencv_core)
semnav_module(map DEPS semnav::core semnav::camera semnav::features semnav::semantics)
semnav_module(matching DEPS semnav::map semnav::features semnav::camera)
semnav_module(optimization DEPS semnav::map semnav::core Ceres::ceres)
semnav_module(tracking DEPS semnav::map semnav::matching semnav::geometry semnav::optimization semnav::features)
semnav_module(mapping DEPS semnav::map semnav::matching semnav::geometry semnav::optimization semnav::semantics)
semnav_module(loop DEPS semnav::map semnav::matching semnav::geometry semnav::optimization semnav::features)
semnav_module(dense DEPS semnav::core semnav::semantics ${OCTOMAP_LIBRARIES})
target_include_directories(semnav_dense PRIVATE ${OCTOMAP_INCLUDE_DIRS})
semnav_module(io DEPS semnav::map opencv_imgcodecs opencv_imgproc JPEG::JPEG ZLIB::ZLIB)
semnav_module(system DEPS semnav::tracking semnav::mapping semnav::loop semnav::io semnav::dense)

add_executable(semnav_run_tum apps/run_tum.cpp)
target_link_libraries(semnav_run_tum PRIVATE semnav::system)
add_executable(semnav_fuzz_inputs apps/fuzz_inputs.cpp)
target_link_libraries(semnav_fuzz_inputs PRIVATE semnav::system)

if(SEMNAV_BUILD_TESTS)
  find_package(GTest REQUIRED)
  enable_testing()
  file(GLOB_RECURSE test_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tests/test_*.cpp)
  add_executable(semnav_tests ${test_sources})
  target_link_libraries(semnav_tests PRIVATE semnav::system GTest::gtest_main)
  target_compile_definitions(semnav_tests PRIVATE SEMNAV_SAMPLE_DIR="${PROJECT_SOURCE_DIR}/data/sample")
  include(GoogleTest)
  gtest_discover_tests(semnav_tests DISCOVERY_TIMEOUT 60)
  # A few hundred mutated inputs on every test run (150 vocabulary and 150 map files among
  # them); `make fuzz` runs thousands under ASan/UBSan.
  add_test(NAME FuzzInputs.MutatedFilesAndSettings
           COMMAND semnav_fuzz_inputs ${PROJECT_SOURCE_DIR}/data/sample 600 7)
endif()

# Google Benchmark micro-benchmarks of the ORB extractor's stages (benchmarks/orb_extractor.py
# runs them and writes the table), of the global bundle adjustment (benchmarks/global_ba.py)
# and of the rigid RANSAC (benchmarks/rigid_ransac.py).
option(SEMNAV_BUILD_BENCH "Build the Google Benchmark micro-benchmarks" ON)
if(SEMNAV_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(semnav_bench_orb bench/bench_orb_extractor.cpp)
  target_link_libraries(semnav_bench_orb PRIVATE semnav::features opencv_imgcodecs benchmark::benchmark)
  target_compile_definitions(semnav_bench_orb PRIVATE SEMNAV_SAMPLE_DIR="${PROJECT_SOURCE_DIR}/data/sample")
  add_executable(semnav_bench_global_ba bench/bench_global_ba.cpp)
  target_link_libraries(semnav_bench_global_ba PRIVATE semnav::optimization benchmark::benchmark)
  add_executable(semnav_bench_rigid_ransac bench/bench_rigid_ransac.cpp)
  target_link_libraries(semnav_bench_rigid_ransac PRIVATE semnav::geometry benchmark::benchmark)
  if(SEMNAV_BUILD_TESTS)  # keeps the benchmarks working; times nothing
    add_test(NAME Bench.GlobalBaCheckMode COMMAND semnav_bench_global_ba --check 30)
    add_test(NAME Bench.OrbExtractorProfileMode COMMAND semnav_bench_orb ${PROJECT_SOURCE_DIR}/data/sample --profile 3)
  endif()
endif()
