reachcast_add_library(reachcast_model
  SOURCES config.cpp networks.cpp export.cpp direct.cpp
  DEPS reachcast_core ${TORCH_LIBRARIES}
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
reachcast_add_test(model_test SOURCES model_test.cpp DEPS reachcast_model nlohmann_json::nlohmann_json)
