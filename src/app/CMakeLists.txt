# Two executables from one main.cpp (see commands.h): reachcast runs the commands that need
# no network without loading LibTorch (it takes most of a second to load) and execs
# reachcast-nn, which has every command, for the others. Building reachcast builds both.
add_library(reachcast_cli OBJECT network_commands.cpp sim_options.cpp cmd_simulate.cpp cmd_bag_info.cpp
            cmd_extract.cpp cmd_analyze.cpp)
target_link_libraries(reachcast_cli PUBLIC reachcast_analysis reachcast_dataset reachcast_features reachcast_stats
                      reachcast_sim reachcast_io reachcast_core CLI11::CLI11 spdlog::spdlog fmt::fmt
                      opencv_core opencv_imgproc)
target_include_directories(reachcast_cli SYSTEM PUBLIC ${OpenCV_INCLUDE_DIRS})

add_executable(reachcast-nn main.cpp command_table.cpp cmd_demo.cpp cmd_calibrate.cpp cmd_model.cpp cmd_train.cpp cmd_replay.cpp cmd_node.cpp
               cmd_facemesh.cpp completion.cpp)
target_link_libraries(reachcast-nn PRIVATE reachcast_cli reachcast_facemesh reachcast_ros reachcast_realtime
                      reachcast_pipelines reachcast_train reachcast_model reachcast_io_codecs)
target_compile_definitions(reachcast-nn PRIVATE REACHCAST_VERSION="${PROJECT_VERSION}" REACHCAST_NETWORKS=1)
target_include_directories(reachcast-nn SYSTEM PRIVATE ${roscpp_INCLUDE_DIRS})

# reachcast's own objects in a library of their own, so that they compile beside reachcast-nn's
# (an executable's dependency holds back its objects' compiling too, not only its link).
add_library(reachcast_light OBJECT main.cpp command_table.cpp)
target_link_libraries(reachcast_light PUBLIC reachcast_cli)
target_compile_definitions(reachcast_light PRIVATE REACHCAST_VERSION="${PROJECT_VERSION}" REACHCAST_NETWORKS=0)
add_executable(reachcast)
target_link_libraries(reachcast PRIVATE reachcast_light reachcast_cli)
add_dependencies(reachcast reachcast-nn)
if(REACHCAST_BUILD_TESTS)
  # No LibTorch may reach reachcast, even through a dependency. (roscpp comes with rosbag's
  # libraries; the release build drops it as unneeded, a sanitizer build keeps it.)
  add_test(NAME Executables.ReachcastLoadsNoLibTorch
           COMMAND sh -c "ldd \"$1\" | grep -E 'libtorch|libc10[.]' && exit 1 || exit 0" sh
                   $<TARGET_FILE:reachcast>)
  set_tests_properties(Executables.ReachcastLoadsNoLibTorch PROPERTIES LABELS unit)
endif()

# The recording commands end to end (the executable above, run as a user would).
reachcast_add_test(recordings_cli_test SOURCES recordings_cli_test.cpp DEPS reachcast_io reachcast_core LABELS slow TIMEOUT 600)
add_dependencies(recordings_cli_test reachcast)

# Every writing command on a full disk and a read-only folder (needs root for tmpfs mounts).
reachcast_add_test(faults_cli_test SOURCES faults_cli_test.cpp DEPS reachcast_core LABELS slow TIMEOUT 900)
add_dependencies(faults_cli_test reachcast)

# kill -9 during the long commands: nothing half-written, a clean rerun (train resumes).
reachcast_add_test(interrupted_cli_test SOURCES interrupted_cli_test.cpp DEPS reachcast_core LABELS slow TIMEOUT 900)
add_dependencies(interrupted_cli_test reachcast)
