reachcast_add_library(reachcast_train
  SOURCES metrics.cpp
  DEPS reachcast_core
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
reachcast_add_test(metrics_test SOURCES metrics_test.cpp DEPS reachcast_train nlohmann_json::nlohmann_json)
