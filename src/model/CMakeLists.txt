# The network's one definition (reachnet.ts.in, TorchScript source) compiled into the library as
# a string, so that no file is read at run time; editing it reruns this step.
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reachnet.ts.in)
file(READ ${CMAKE_CURRENT_SOURCE_DIR}/reachnet.ts.in REACHNET_SOURCE)
file(CONFIGURE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/reachnet_source.cpp
     CONTENT "// Generated from src/model/reachnet.ts.in by src/model/CMakeLists.txt: edit that file.\n#include \"definition.h\"\nnamespace reachcast::model {\nconst char* const kReachNetSource = R\"reachnet(@REACHNET_SOURCE@)reachnet\";\n}  // namespace reachcast::model\n"
     @ONLY)
reachcast_add_library(reachcast_model
  SOURCES config.cpp parameters.cpp describe.cpp definition.cpp networks.cpp export.cpp direct.cpp threads.cpp trees.cpp deploy.cpp ${CMAKE_CURRENT_BINARY_DIR}/reachnet_source.cpp
  DEPS reachcast_core ${TORCH_LIBRARIES}
  PRIVATE_DEPS nlohmann_json::nlohmann_json xgboost::xgboost)
# direct.cpp splits its products over the intra-op threads with at::parallel_for, a header
# template: without OpenMP in this translation unit its `#pragma omp parallel` is ignored and
# every part runs on the calling thread. LibTorch's own OpenMP runtime (libgomp) serves it.
find_package(OpenMP REQUIRED COMPONENTS CXX)
set_source_files_properties(direct.cpp threads.cpp PROPERTIES COMPILE_OPTIONS "${OpenMP_CXX_FLAGS}")
target_link_libraries(reachcast_model PRIVATE OpenMP::OpenMP_CXX)
reachcast_add_test(model_test SOURCES model_test.cpp DEPS reachcast_model nlohmann_json::nlohmann_json)
# The few-rows kernel's AVX2 path (direct.cpp), on machines whose AVX-512 path the other
# tests take: the streamed pieces against the whole window again, AVX-512 switched off.
reachcast_add_test_variant(Model.StreamedPiecesOnTheAvx2Kernel model_test Model.StreamedPiecesGiveTheWholeWindowLogits ENVIRONMENT RC_NO_AVX512=1)
