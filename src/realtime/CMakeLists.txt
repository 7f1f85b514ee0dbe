reachcast_add_library(reachcast_realtime
  SOURCES predictor.cpp replay.cpp latency_watch.cpp
  DEPS reachcast_core reachcast_io reachcast_features reachcast_model reachcast_stats
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
reachcast_add_test(realtime_test SOURCES realtime_test.cpp
  DEPS reachcast_realtime reachcast_train reachcast_dataset reachcast_sim reachcast_model LABELS slow TIMEOUT 600)
