add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE reachcast_sim reachcast_io reachcast_core benchmark::benchmark)
add_executable(model_bench model_bench.cpp)
target_link_libraries(model_bench PRIVATE reachcast_model benchmark::benchmark)
