reachcast_add_library(reachcast_core
  SOURCES region.cpp rng.cpp time.cpp error.cpp samples.cpp allocator.cpp atomic_file.cpp progress.cpp cpu_clock.cpp
          scheduling.cpp build_info.cpp install_paths.cpp)
# The git revision, refreshed at every build (the file changes only when the revision does).
set(REACHCAST_GIT_REVISION_CPP ${CMAKE_CURRENT_BINARY_DIR}/git_revision.cpp)
add_custom_target(reachcast_git_revision
  COMMAND ${CMAKE_COMMAND} -DSRC=${PROJECT_SOURCE_DIR} -DOUT=${REACHCAST_GIT_REVISION_CPP}
          -P ${PROJECT_SOURCE_DIR}/cmake/GitRevision.cmake
  BYPRODUCTS ${REACHCAST_GIT_REVISION_CPP}
  COMMENT "git revision")
target_sources(reachcast_core PRIVATE ${REACHCAST_GIT_REVISION_CPP})
add_dependencies(reachcast_core reachcast_git_revision)
target_compile_definitions(reachcast_core PRIVATE REACHCAST_VERSION="${PROJECT_VERSION}")
target_link_libraries(reachcast_core PRIVATE ${CMAKE_DL_LIBS})
reachcast_add_test(core_test SOURCES core_test.cpp DEPS reachcast_core)
