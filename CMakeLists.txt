cmake_minimum_required(VERSION 3.22)
project(reachcast VERSION 0.1.0 LANGUAGES C CXX)  # C: the test types Cyclone DDS's idlc generates

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
# Position-independent code throughout: the Python module (python/) links the layers' static
# libraries into a shared object.
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
include(GNUInstallDirs)
if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# Debian's ROS1 CMake configs probe Python; the default python3 on PATH here is another
# interpreter without the ROS modules, so pin the system one.
set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "System Python with Debian's ROS modules")
set(PYTHON_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "System Python with Debian's ROS modules")

find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CCACHE_PROGRAM})
endif()

option(REACHCAST_BUILD_TESTS "Build the GoogleTest suites" ON)
option(REACHCAST_BUILD_BENCHMARKS "Build the Google Benchmark programs" ON)
option(REACHCAST_FUZZ "Also build the libFuzzer targets (clang; scripts/fuzz.sh)" OFF)
option(REACHCAST_BUILD_PYTHON "Build the Python package (pybind11; python/)" ON)
# Each target's sources compiled in batches (CMake's unity build): a source that includes
# LibTorch spends about 6 s instantiating the header's templates again even with the
# precompiled header (g++ -ftime-report on an empty source: 5.7 s of its 6.4 s), and one that
# includes CLI11 or roscpp a few seconds parsing them. Measured on the demo's two executables
# (scripts/build.sh reachcast, no compiler cache hits; the steps' times in .ninja_log): 868
# compiler core-seconds one source at a time, 586 in batches of 8. Turn it off
# (-DREACHCAST_UNITY_BUILD=OFF) to rebuild one edited source alone.
option(REACHCAST_UNITY_BUILD "Compile each target's sources in batches of 8 (CMake's unity build)" ON)
if(REACHCAST_UNITY_BUILD)
  set(CMAKE_UNITY_BUILD ON)
  set(CMAKE_UNITY_BUILD_BATCH_SIZE 8)
  # A batch includes its sources, so GCC takes every source but the first for a header and
  # warns of a class in it holding a type of the source's own anonymous namespace (a pimpl's
  # Impl does): true of headers, not of these sources.
  add_compile_options($<$<COMPILE_LANGUAGE:CXX>:-Wno-subobject-linkage>)
endif()

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(OpenCV REQUIRED COMPONENTS core imgproc imgcodecs)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(fmt REQUIRED)
find_package(spdlog REQUIRED)
find_package(rosbag REQUIRED)
find_package(roscpp REQUIRED)
find_package(Torch REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(ROSMSGS REQUIRED IMPORTED_TARGET sensor_msgs std_msgs)
pkg_check_modules(ROSNODEMSGS REQUIRED IMPORTED_TARGET visualization_msgs diagnostic_msgs)
# ROS 2 recordings: MCAP chunk compression, CRC-32, rosbag2's metadata.yaml
pkg_check_modules(LZ4 REQUIRED IMPORTED_TARGET liblz4)
pkg_check_modules(ZSTD REQUIRED IMPORTED_TARGET libzstd)
find_package(ZLIB REQUIRED)
find_package(PNG REQUIRED)
find_package(yaml-cpp REQUIRED)
# ROS 2's wire without a ROS 2 installation: Fast DDS (ROS 2's default middleware) for the
# node, play and record; Cyclone DDS (the other implementation ROS 2 ships) only for the test
# that checks the node against it.
find_package(fastrtps 2.9 REQUIRED)
find_package(fastcdr REQUIRED)
if(REACHCAST_BUILD_TESTS)
  find_package(CycloneDDS 0.10 REQUIRED)
endif()
# The classical baseline: XGBoost's C API (libxgboost-dev). Found by hand: Debian's package
# config also imports the `xgboost` command-line program, which libxgboost-dev lacks.
find_path(XGBOOST_INCLUDE_DIR xgboost/c_api.h REQUIRED)
find_library(XGBOOST_LIBRARY xgboost REQUIRED)
add_library(xgboost::xgboost UNKNOWN IMPORTED)
set_target_properties(xgboost::xgboost PROPERTIES IMPORTED_LOCATION "${XGBOOST_LIBRARY}"
  INTERFACE_INCLUDE_DIRECTORIES "${XGBOOST_INCLUDE_DIR}")

# Where the setup step puts MediaPipe's npm package (canonical face geometry).
set(REACHCAST_MEDIAPIPE_DIR "${PROJECT_SOURCE_DIR}/third_party/mediapipe/node_modules/@mediapipe/face_mesh"
    CACHE PATH "Folder of the @mediapipe/face_mesh npm package")
# Where the setup step puts the face detector and landmark models it extracts from it.
set(REACHCAST_FACEMESH_MODELS_DIR "${PROJECT_SOURCE_DIR}/third_party/mediapipe/models"
    CACHE PATH "Folder of face_detection_short_range.tflite and face_landmark.tflite")

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${PROJECT_BINARY_DIR}/bin)
include(cmake/ReachcastHelpers.cmake)
if(REACHCAST_BUILD_TESTS)
  enable_testing()
  find_package(GTest REQUIRED)
endif()

add_subdirectory(src/core)
add_subdirectory(src/study)
add_subdirectory(src/io)
add_subdirectory(src/sim)
add_subdirectory(src/stats)
add_subdirectory(src/features)
add_subdirectory(src/dataset)
add_subdirectory(src/analysis)
add_subdirectory(src/model)
add_subdirectory(src/train)
add_subdirectory(src/pipelines)
add_subdirectory(src/facemesh)
add_subdirectory(src/realtime)
add_subdirectory(src/ros)
add_subdirectory(src/app)
# LibTorch's headers precompiled for the libraries whose sources include them (most of the
# build's time): one for the model layer (compiled with OpenMP), one shared by the others,
# made in the one whose definitions are the fewest (GCC takes a header made with fewer macros).
# Their sources that include no LibTorch skip it (loading it costs them more than their own
# text; a source left off the list still compiles, only slower). The executables that include
# LibTorch take the shared one too, at the end of this file.
option(REACHCAST_PRECOMPILE_TORCH "Precompile LibTorch's headers for the libraries that include them" ON)
if(REACHCAST_PRECOMPILE_TORCH)
  reachcast_precompile_torch(FIRST reachcast_model SKIP model/config.cpp model/parameters.cpp model/describe.cpp
                             ${PROJECT_BINARY_DIR}/src/model/reachnet_source.cpp)
  reachcast_precompile_torch(FIRST reachcast_realtime OTHERS reachcast_train reachcast_ros reachcast_facemesh
                             SKIP realtime/latency_watch.cpp train/metrics.cpp train/calibration.cpp train/jobs.cpp ros/protocol.cpp
                             ros/dds.cpp)
endif()
if(REACHCAST_BUILD_PYTHON)
  add_subdirectory(python)
endif()
include(cmake/Install.cmake)
# docs/architecture.md's table of the layers' dependencies is generated from the build;
# the test fails when the doc and the build disagree.
include(cmake/LayerDependencies.cmake)
reachcast_write_layer_table(${PROJECT_BINARY_DIR}/layer_table.md)
if(REACHCAST_BUILD_TESTS)
  add_test(NAME Docs.ArchitectureMatchesTheBuild
           COMMAND ${CMAKE_COMMAND} -DTABLE=${PROJECT_BINARY_DIR}/layer_table.md
                   -DDOC=${PROJECT_SOURCE_DIR}/docs/architecture.md -P ${PROJECT_SOURCE_DIR}/cmake/LayerDependencies.cmake)
  set_tests_properties(Docs.ArchitectureMatchesTheBuild PROPERTIES LABELS unit)
  # The house style (.clang-format) and a comment at the top of every .cpp.
  add_test(NAME Style.ClangFormat COMMAND ${PROJECT_SOURCE_DIR}/scripts/check-style.sh)
  set_tests_properties(Style.ClangFormat PROPERTIES LABELS unit)
endif()
add_subdirectory(tests/fuzz)
if(REACHCAST_BUILD_BENCHMARKS)
  find_package(benchmark REQUIRED)
  add_subdirectory(bench)
endif()

# The executables whose sources include LibTorch (reachcast-nn, the tests, benchmarks and fuzz
# replays of the networks, the Python module) take the libraries' shared precompiled header:
# they compile position-independent (-fPIC) as the libraries do, since GCC refuses a header
# made with -fPIC to an executable's default -fPIE (-Winvalid-pch: "created and used with
# different settings of -fpie"). Their sources without LibTorch skip it.
if(REACHCAST_PRECOMPILE_TORCH)
  set(torch_executables reachcast-nn)
  foreach(t model_test realtime_test facemesh_test augment_test candidates_test trainer_test model_bench
            decision_bench trees_bench facemesh_bench fuzz_replay_run_manifest fuzz_replay_tflite _reachcast)
    if(TARGET ${t})
      list(APPEND torch_executables ${t})
    endif()
  endforeach()
  # CMake gives an executable -fPIE for POSITION_INDEPENDENT_CODE; these get -fPIC itself.
  set_target_properties(${torch_executables} PROPERTIES POSITION_INDEPENDENT_CODE OFF)
  foreach(t ${torch_executables})
    target_compile_options(${t} PRIVATE -fPIC)
  endforeach()
  reachcast_precompile_torch(FROM reachcast_realtime OTHERS ${torch_executables}
                             SKIP app/main.cpp app/command_table.cpp app/cmd_demo.cpp app/cmd_calibrate.cpp
                             app/cmd_replay.cpp app/cmd_node.cpp app/completion.cpp
                             ${PROJECT_SOURCE_DIR}/tests/fuzz/replay_main.cpp)
endif()
