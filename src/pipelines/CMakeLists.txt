# The pipelines the commands run (demo, calibrate) as library functions: each step callable and
# tested without the command line.
reachcast_add_library(reachcast_pipelines
  SOURCES demo.cpp calibrate.cpp
  DEPS reachcast_core reachcast_sim reachcast_dataset reachcast_analysis reachcast_train
  PRIVATE_DEPS reachcast_study reachcast_io reachcast_features)
reachcast_add_test(pipelines_test SOURCES pipelines_test.cpp
  DEPS reachcast_pipelines reachcast_train reachcast_core nlohmann_json::nlohmann_json LABELS slow TIMEOUT 900)
