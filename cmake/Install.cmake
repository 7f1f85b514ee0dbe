# Installation (cmake --install build [--prefix P]) and the Debian packages (cpack in build/):
#   Runtime (package reachcast): the executables, MediaPipe's assets and face models in
#     share/reachcast (found from the executable: core/install_paths.h), bash completion,
#     the Python package, the docs;
#   Development (package reachcast-dev): the layers' static libraries and headers with
#     reachcastConfig.cmake (find_package(reachcast); targets reachcast::<layer>).
include(CMakePackageConfigHelpers)

install(TARGETS reachcast reachcast-nn RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR} COMPONENT Runtime)

# MediaPipe's face mesh package: the files reachcast reads (its geometry, in the packed
# assets the loader indexes) with its licence statement (package.json: Apache-2.0).
set(_mediapipe_files face_mesh_solution_packed_assets_loader.js face_mesh_solution_packed_assets.data package.json README.md)
foreach(f ${_mediapipe_files})
  install(FILES ${REACHCAST_MEDIAPIPE_DIR}/${f} DESTINATION ${CMAKE_INSTALL_DATADIR}/reachcast/mediapipe/face_mesh
          COMPONENT Runtime)
endforeach()
install(FILES ${REACHCAST_FACEMESH_MODELS_DIR}/face_detection_short_range.tflite
              ${REACHCAST_FACEMESH_MODELS_DIR}/face_landmark.tflite
        DESTINATION ${CMAKE_INSTALL_DATADIR}/reachcast/models COMPONENT Runtime)

# Bash completion, generated from the command table by the built executable.
set(REACHCAST_COMPLETION ${PROJECT_BINARY_DIR}/share/bash-completion/completions/reachcast)
add_custom_command(OUTPUT ${REACHCAST_COMPLETION}
  COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/share/bash-completion/completions
  COMMAND ${PROJECT_SOURCE_DIR}/cmake/completion.sh $<TARGET_FILE:reachcast-nn> ${REACHCAST_COMPLETION}
  DEPENDS reachcast-nn ${PROJECT_SOURCE_DIR}/cmake/completion.sh
  COMMENT "bash completion from the command table")
add_custom_target(reachcast_completion ALL DEPENDS ${REACHCAST_COMPLETION})
install(FILES ${REACHCAST_COMPLETION} DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions COMPONENT Runtime)

install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} COMPONENT Runtime)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs/ DESTINATION ${CMAKE_INSTALL_DOCDIR}/docs COMPONENT Runtime)

# The C++ package.
set(REACHCAST_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/reachcast)
install(EXPORT reachcastTargets NAMESPACE reachcast:: DESTINATION ${REACHCAST_CMAKE_DIR} COMPONENT Development)
configure_package_config_file(${PROJECT_SOURCE_DIR}/cmake/reachcastConfig.cmake.in
  ${PROJECT_BINARY_DIR}/reachcastConfig.cmake INSTALL_DESTINATION ${REACHCAST_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/reachcastConfigVersion.cmake
  VERSION ${PROJECT_VERSION} COMPATIBILITY SameMinorVersion)
install(FILES ${PROJECT_BINARY_DIR}/reachcastConfig.cmake ${PROJECT_BINARY_DIR}/reachcastConfigVersion.cmake
        DESTINATION ${REACHCAST_CMAKE_DIR} COMPONENT Development)

# Debian packages: cpack -G DEB in the build folder (scripts/package.sh). dpkg-shlibdeps
# adds the shared libraries the executables and the Python module link; the rest is listed.
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME reachcast)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "early prediction of reaching targets for assistive robots (Takase & Yamazaki)")
set(CPACK_PACKAGE_CONTACT "reachcast maintainers <reachcast@localhost>")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_DEB_COMPONENT_INSTALL ON)
set(CPACK_COMPONENTS_ALL Runtime Development)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_RUNTIME_PACKAGE_NAME reachcast)
# The fast BLAS for LibTorch (the reference one is 2-3x slower), the Python package's modules.
set(CPACK_DEBIAN_RUNTIME_PACKAGE_DEPENDS "libopenblas0-openmp, python3, python3-numpy, python3-pandas")
set(CPACK_DEBIAN_RUNTIME_PACKAGE_RECOMMENDS "python3-matplotlib, python3-torch, bash-completion")
set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_NAME reachcast-dev)
set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_DEPENDS
    "reachcast (= ${PROJECT_VERSION}), cmake, pkg-config, libtorch-dev, libopencv-dev, libeigen3-dev, nlohmann-json3-dev, libspdlog-dev, libfmt-dev, libboost-math-dev, librosbag-dev, libroscpp-dev, libsensor-msgs-dev, libstd-msgs-dev, libvisualization-msgs-dev, libdiagnostic-msgs-dev, liblz4-dev, libzstd-dev, zlib1g-dev, libpng-dev, libyaml-cpp-dev, libfastrtps-dev, libfastcdr-dev, libxgboost-dev")
set(CPACK_DEBIAN_DEVELOPMENT_PACKAGE_SECTION libdevel)
include(CPack)

if(REACHCAST_BUILD_TESTS)
  # The packages built, resolved by apt, unpacked into a clean prefix and used from there.
  # Run alone (RUN_SERIAL): its demo trains on both cores, and beside the other tests' training
  # it once took 1020 s instead of 67 s, which held the whole suite's end back.
  add_test(NAME Package.DebInstallsAndRunsTheDemo
           COMMAND ${PROJECT_SOURCE_DIR}/tests/package/package_test.sh ${PROJECT_BINARY_DIR} ${PROJECT_SOURCE_DIR}
                   ${PROJECT_BINARY_DIR}/package_test)
  set_tests_properties(Package.DebInstallsAndRunsTheDemo PROPERTIES LABELS slow TIMEOUT 1200 RUN_SERIAL TRUE)
endif()
