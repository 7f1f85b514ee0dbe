# The study's facts: the protocol's numbers, the seeded target order, the paper's tables.
reachcast_add_library(reachcast_study SOURCES facts.cpp DEPS reachcast_core)
reachcast_add_test(study_test SOURCES study_test.cpp DEPS reachcast_study)
