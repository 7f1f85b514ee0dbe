# A C++ user of an installed reachcast (tests/package/package_test.sh): find_package and one
# layer's target, as the README shows.
cmake_minimum_required(VERSION 3.22)
project(reachcast_consumer LANGUAGES CXX)
set(CMAKE_CXX_STANDARD 17)
find_package(reachcast 0.1 REQUIRED)
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE reachcast::realtime)
