reachcast_add_library(reachcast_sim
  SOURCES duration_model.cpp lab.cpp participant.cpp schedule.cpp body.cpp imu_model.cpp
          depth_renderer.cpp face_model.cpp simulator.cpp variability.cpp
  DEPS reachcast_core reachcast_study reachcast_io Eigen3::Eigen
  PRIVATE_DEPS nlohmann_json::nlohmann_json)
# The renderer's per-pixel loops are written to vectorise; -O3 lets GCC do it.
set_source_files_properties(depth_renderer.cpp PROPERTIES COMPILE_OPTIONS "-O3")
target_compile_definitions(reachcast_sim PRIVATE
  REACHCAST_MEDIAPIPE_DIR="${REACHCAST_MEDIAPIPE_DIR}"
  REACHCAST_VERSION="${PROJECT_VERSION}")

reachcast_add_test(sim_test SOURCES sim_test.cpp
  DEPS reachcast_sim reachcast_io reachcast_core nlohmann_json::nlohmann_json)
