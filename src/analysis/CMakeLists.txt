reachcast_add_library(reachcast_analysis
  SOURCES analysis.cpp figures.cpp report.cpp
  DEPS reachcast_core reachcast_io reachcast_stats
  PRIVATE_DEPS reachcast_study nlohmann_json::nlohmann_json opencv_core opencv_imgproc)
target_include_directories(reachcast_analysis SYSTEM PRIVATE ${OpenCV_INCLUDE_DIRS})
target_compile_definitions(reachcast_analysis PRIVATE REACHCAST_VERSION="${PROJECT_VERSION}")
reachcast_add_test(analysis_test SOURCES analysis_test.cpp
  DEPS reachcast_analysis reachcast_sim reachcast_io reachcast_core nlohmann_json::nlohmann_json ${OpenCV_LIBS})
