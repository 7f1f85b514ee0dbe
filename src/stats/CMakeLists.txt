reachcast_add_library(reachcast_stats SOURCES stats.cpp DEPS reachcast_core PRIVATE_DEPS Boost::boost)
reachcast_add_test(stats_test SOURCES stats_test.cpp
  DEPS reachcast_stats reachcast_sim nlohmann_json::nlohmann_json)
