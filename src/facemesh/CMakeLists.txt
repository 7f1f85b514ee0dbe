# TFLite models on LibTorch, and MediaPipe's face mesh pipeline on them.
find_program(FLATC_EXECUTABLE flatc REQUIRED)
set(TFLITE_GENERATED ${CMAKE_CURRENT_BINARY_DIR}/tflite_subset_generated.h)
add_custom_command(
  OUTPUT ${TFLITE_GENERATED}
  COMMAND ${FLATC_EXECUTABLE} --cpp -o ${CMAKE_CURRENT_BINARY_DIR} ${CMAKE_CURRENT_SOURCE_DIR}/tflite_subset.fbs
  DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/tflite_subset.fbs
  COMMENT "flatc: TFLite schema subset")
reachcast_add_library(reachcast_facemesh
  SOURCES tflite.cpp tflite_bounds.cpp face_mesh.cpp ${TFLITE_GENERATED}
  DEPS reachcast_core ${TORCH_LIBRARIES} ${OpenCV_LIBS})
target_include_directories(reachcast_facemesh PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
target_compile_definitions(reachcast_facemesh PRIVATE REACHCAST_FACEMESH_MODELS_DIR="${REACHCAST_FACEMESH_MODELS_DIR}")
reachcast_add_test(facemesh_test SOURCES facemesh_test.cpp DEPS reachcast_facemesh reachcast_io reachcast_io_codecs nlohmann_json::nlohmann_json)
# The fused ADD+PRELU step's plain loop (tflite.cpp), on machines whose AVX2 path the other
# tests take: the fused graph against the operators one by one again, AVX2 switched off.
reachcast_add_test_variant(Tflite.FusedStepsOnThePlainLoop facemesh_test Tflite.FusedAddAndPreluGiveTheOperatorsOwnValues ENVIRONMENT RC_NO_AVX2=1)
if(TARGET facemesh_test)
  target_compile_definitions(facemesh_test PRIVATE REACHCAST_FACEMESH_MODELS_DIR="${REACHCAST_FACEMESH_MODELS_DIR}")
  target_include_directories(facemesh_test PRIVATE ${CMAKE_CURRENT_BINARY_DIR})
endif()
