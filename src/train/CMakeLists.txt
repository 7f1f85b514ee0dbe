reachcast_add_library(reachcast_train
  SOURCES metrics.cpp trainer.cpp augment.cpp protocol.cpp recipe_search.cpp records.cpp tensors.cpp run.cpp jobs.cpp run_artefacts.cpp reports.cpp early.cpp distributed.cpp baseline.cpp calibration.cpp candidates.cpp seeds.cpp
  DEPS reachcast_core reachcast_study reachcast_io reachcast_dataset reachcast_model
  PRIVATE_DEPS reachcast_analysis reachcast_stats nlohmann_json::nlohmann_json xgboost::xgboost spdlog::spdlog fmt::fmt)
reachcast_add_test(augment_test SOURCES augment_test.cpp DEPS reachcast_train)
reachcast_add_test(candidates_test SOURCES candidates_test.cpp DEPS reachcast_train)
reachcast_add_test(metrics_test SOURCES metrics_test.cpp DEPS reachcast_train nlohmann_json::nlohmann_json)
reachcast_add_test(trainer_test SOURCES trainer_test.cpp
  DEPS reachcast_train reachcast_dataset reachcast_sim reachcast_model LABELS slow TIMEOUT 600)
# Protocol.FitsInTwoProcessesGiveTheSameRuns starts reachcast-nn as its fit worker (jobs.h).
if(TARGET trainer_test)
  add_dependencies(trainer_test reachcast-nn)
endif()
