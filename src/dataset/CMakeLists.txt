reachcast_add_library(reachcast_dataset
  SOURCES dataset.cpp extract.cpp import.cpp annotate.cpp
  DEPS reachcast_core reachcast_io reachcast_features
  PRIVATE_DEPS nlohmann_json::nlohmann_json opencv_core opencv_imgproc)
reachcast_add_test(dataset_test SOURCES dataset_test.cpp
  DEPS reachcast_dataset reachcast_features reachcast_sim reachcast_io reachcast_core nlohmann_json::nlohmann_json ${OpenCV_LIBS})
