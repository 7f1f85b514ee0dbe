reachcast_add_library(reachcast_core
  SOURCES region.cpp rng.cpp time.cpp error.cpp samples.cpp allocator.cpp atomic_file.cpp progress.cpp cpu_clock.cpp scheduling.cpp)
reachcast_add_test(core_test SOURCES core_test.cpp DEPS reachcast_core)
