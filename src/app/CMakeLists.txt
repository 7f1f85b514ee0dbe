add_executable(reachcast main.cpp sim_options.cpp cmd_simulate.cpp cmd_demo.cpp cmd_bag_info.cpp cmd_extract.cpp cmd_analyze.cpp cmd_model.cpp cmd_train.cpp cmd_replay.cpp cmd_node.cpp cmd_facemesh.cpp)
target_link_libraries(reachcast PRIVATE reachcast_facemesh reachcast_ros reachcast_realtime reachcast_train reachcast_model reachcast_analysis reachcast_dataset reachcast_features reachcast_stats reachcast_sim reachcast_io reachcast_core CLI11::CLI11 spdlog::spdlog fmt::fmt ${OpenCV_LIBS})
target_compile_definitions(reachcast PRIVATE REACHCAST_VERSION="${PROJECT_VERSION}")
target_include_directories(reachcast SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})

# The recording commands end to end (the executable above, run as a user would).
reachcast_add_test(recordings_cli_test SOURCES recordings_cli_test.cpp DEPS reachcast_core LABELS slow TIMEOUT 600)
add_dependencies(recordings_cli_test reachcast)

# Every writing command on a full disk and a read-only folder (needs root for tmpfs mounts).
reachcast_add_test(faults_cli_test SOURCES faults_cli_test.cpp DEPS reachcast_core LABELS slow TIMEOUT 900)
add_dependencies(faults_cli_test reachcast)

# kill -9 during the long commands: nothing half-written, a clean rerun (train resumes).
reachcast_add_test(interrupted_cli_test SOURCES interrupted_cli_test.cpp DEPS reachcast_core LABELS slow TIMEOUT 900)
add_dependencies(interrupted_cli_test reachcast)
