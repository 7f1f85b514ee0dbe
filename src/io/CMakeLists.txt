reachcast_add_library(reachcast_io
  SOURCES topic_map.cpp recording.cpp ros1_bag.cpp msg_conversion.cpp annotations.cpp csv.cpp files.cpp
          mcap.cpp cdr.cpp rosbag2.cpp png.cpp
  DEPS reachcast_core nlohmann_json::nlohmann_json
  PRIVATE_DEPS ${rosbag_LIBRARIES} PkgConfig::ROSMSGS PkgConfig::ROSNODEMSGS PkgConfig::LZ4 PkgConfig::ZSTD ZLIB::ZLIB PNG::PNG yaml-cpp)
target_include_directories(reachcast_io SYSTEM PRIVATE ${rosbag_INCLUDE_DIRS})

# JPEG and PNG colour images through OpenCV's imgcodecs: a library of its own, so that the light
# `reachcast` executable (which links reachcast_io) loads no imgcodecs.
reachcast_add_library(reachcast_io_codecs SOURCES image_codecs.cpp
  DEPS reachcast_io PRIVATE_DEPS opencv_core opencv_imgproc opencv_imgcodecs)
target_include_directories(reachcast_io_codecs SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})

reachcast_add_test(io_test SOURCES io_test.cpp
  DEPS reachcast_io reachcast_core nlohmann_json::nlohmann_json ${rosbag_LIBRARIES} PkgConfig::ROSMSGS)
target_include_directories(io_test SYSTEM PRIVATE ${rosbag_INCLUDE_DIRS})

reachcast_add_test(mcap_test SOURCES mcap_test.cpp
  DEPS reachcast_io reachcast_core nlohmann_json::nlohmann_json ${rosbag_LIBRARIES} PkgConfig::ROSMSGS PkgConfig::ROSNODEMSGS yaml-cpp)
target_include_directories(mcap_test SYSTEM PRIVATE ${rosbag_INCLUDE_DIRS})
