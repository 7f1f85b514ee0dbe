# The live node: the only layer besides io that includes ROS headers (it uses io's public
# message converters, reachcast/io/msg_conversion.h).
reachcast_add_library(reachcast_ros
  SOURCES node.cpp live_core.cpp protocol.cpp dds.cpp ros2.cpp
  DEPS reachcast_realtime reachcast_model reachcast_io reachcast_study reachcast_core
  PRIVATE_DEPS reachcast_facemesh reachcast_io_codecs nlohmann_json::nlohmann_json spdlog::spdlog fmt::fmt opencv_core opencv_imgproc opencv_imgcodecs opencv_highgui ${roscpp_LIBRARIES} PkgConfig::ROSMSGS PkgConfig::ROSNODEMSGS fastrtps fastcdr)
target_include_directories(reachcast_ros SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})
# io's CDR codec (io's private header cdr.h, shared with this layer): the ROS 2 node's messages.
target_include_directories(reachcast_ros PRIVATE ${PROJECT_SOURCE_DIR}/src/io)
target_include_directories(reachcast_ros SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})
target_link_libraries(reachcast_ros PUBLIC ${roscpp_LIBRARIES})

reachcast_add_test(ros_test SOURCES ros_test.cpp
  DEPS reachcast_ros reachcast_realtime reachcast_train reachcast_dataset reachcast_sim nlohmann_json::nlohmann_json
       ${roscpp_LIBRARIES} PkgConfig::ROSMSGS opencv_core opencv_imgcodecs LABELS slow TIMEOUT 600)
target_include_directories(ros_test SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})

reachcast_add_test(protocol_test SOURCES protocol_test.cpp
  DEPS reachcast_ros reachcast_study reachcast_io nlohmann_json::nlohmann_json ${roscpp_LIBRARIES} PkgConfig::ROSMSGS
       opencv_core opencv_imgproc opencv_imgcodecs LABELS slow TIMEOUT 300)
target_include_directories(protocol_test SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})

# The ROS 2 node against the other DDS implementation: Cyclone DDS with ROS 2's types
# compiled by its idlc (tests/ros2_idl).
if(REACHCAST_BUILD_TESTS)
  idlc_generate(TARGET reachcast_ros2_test_types FILES ${PROJECT_SOURCE_DIR}/tests/ros2_idl/ros2_types.idl
                DEFAULT_EXTENSIBILITY final)
  reachcast_add_test(ros2_test SOURCES ros2_test.cpp
    DEPS reachcast_ros reachcast_realtime reachcast_train reachcast_dataset reachcast_sim reachcast_io
         nlohmann_json::nlohmann_json reachcast_ros2_test_types CycloneDDS::ddsc PkgConfig::ROSMSGS opencv_core opencv_imgcodecs
         LABELS slow TIMEOUT 600)
  target_include_directories(ros2_test PRIVATE ${PROJECT_SOURCE_DIR}/src/io)
  target_include_directories(ros2_test SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})
endif()
