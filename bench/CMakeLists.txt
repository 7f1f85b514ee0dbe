add_executable(sim_bench sim_bench.cpp)
target_link_libraries(sim_bench PRIVATE reachcast_sim reachcast_io reachcast_core benchmark::benchmark)
add_executable(model_bench model_bench.cpp)
target_link_libraries(model_bench PRIVATE reachcast_model reachcast_features reachcast_core nlohmann_json::nlohmann_json)
add_executable(facemesh_bench facemesh_bench.cpp)
target_link_libraries(facemesh_bench PRIVATE reachcast_facemesh reachcast_core nlohmann_json::nlohmann_json)
add_executable(decision_bench decision_bench.cpp)
target_link_libraries(decision_bench PRIVATE reachcast_model reachcast_core nlohmann_json::nlohmann_json)
# Mutated face models through `reachcast facemesh`: each case's time and memory (docs/facemesh.md).
add_executable(tflite_mutations tflite_mutations.cpp)
target_link_libraries(tflite_mutations PRIVATE reachcast_core ${OpenCV_LIBS})
# A trees or blend artefact's decision work piece by piece (docs/model.md, "The deployed model").
add_executable(trees_bench trees_bench.cpp)
target_link_libraries(trees_bench PRIVATE reachcast_model reachcast_core nlohmann_json::nlohmann_json)
