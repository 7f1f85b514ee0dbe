add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE reachcast_sim reachcast_io reachcast_core benchmark::benchmark)
