reachcast_add_library(reachcast_features
  SOURCES features.cpp onset.cpp
  DEPS reachcast_core reachcast_stats
  PRIVATE_DEPS opencv_core opencv_imgproc)
target_include_directories(reachcast_features SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
