# reachcast_add_library(NAME SOURCES ... DEPS ...)
#   One library per layer: public headers under include/, sources beside them.
function(reachcast_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;DEPS;PRIVATE_DEPS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
                                            $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
                                     PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
  target_link_libraries(${name} PUBLIC ${ARG_DEPS} PRIVATE ${ARG_PRIVATE_DEPS})
  target_compile_options(${name} PRIVATE -Wall -Wextra -Wno-unused-parameter)
  # Installed for C++ users (cmake --install, the reachcast-dev package) as reachcast::<layer>,
  # e.g. reachcast::realtime; find_package(reachcast) (cmake/reachcastConfig.cmake.in).
  string(REGEX REPLACE "^reachcast_" "" short ${name})
  set_target_properties(${name} PROPERTIES EXPORT_NAME ${short})
  add_library(reachcast::${short} ALIAS ${name})
  install(TARGETS ${name} EXPORT reachcastTargets ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR} COMPONENT Development)
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/include)
    install(DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/include/ DESTINATION ${CMAKE_INSTALL_INCLUDEDIR} COMPONENT Development)
  endif()
endfunction()

# reachcast_add_test(NAME SOURCES ... DEPS ... [LABELS ...] [TIMEOUT s])
#   One GoogleTest executable, registered with CTest test by test.
function(reachcast_add_test name)
  if(NOT REACHCAST_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "TIMEOUT" "SOURCES;DEPS;LABELS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_include_directories(${name} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR} ${PROJECT_SOURCE_DIR}/tests)
  target_link_libraries(${name} PRIVATE ${ARG_DEPS} GTest::gtest GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE
    REACHCAST_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    REACHCAST_BINARY_DIR="${PROJECT_BINARY_DIR}")
  if(NOT ARG_TIMEOUT)
    set(ARG_TIMEOUT 300)
  endif()
  # Slower builds (sanitizers) scale every test's limit.
  if(REACHCAST_TIMEOUT_SCALE)
    math(EXPR ARG_TIMEOUT "${ARG_TIMEOUT} * ${REACHCAST_TIMEOUT_SCALE}")
  endif()
  if(NOT ARG_LABELS)
    set(ARG_LABELS unit)
  endif()
  include(GoogleTest)
  gtest_discover_tests(${name}
    WORKING_DIRECTORY ${PROJECT_BINARY_DIR}
    PROPERTIES LABELS "${ARG_LABELS}" TIMEOUT ${ARG_TIMEOUT}
    DISCOVERY_TIMEOUT 60)
endfunction()

# reachcast_add_test_variant(NAME EXECUTABLE FILTER ENVIRONMENT VAR=VALUE)
#   One test of a GoogleTest executable again under an environment variable (a code path the
#   machine would not take otherwise: a plainer kernel than its CPU allows).
function(reachcast_add_test_variant name executable filter)
  if(NOT REACHCAST_BUILD_TESTS)
    return()
  endif()
  cmake_parse_arguments(ARG "" "" "ENVIRONMENT" ${ARGN})
  set(timeout 300)
  if(REACHCAST_TIMEOUT_SCALE)
    math(EXPR timeout "${timeout} * ${REACHCAST_TIMEOUT_SCALE}")
  endif()
  add_test(NAME ${name} COMMAND ${executable} --gtest_filter=${filter} WORKING_DIRECTORY ${PROJECT_BINARY_DIR})
  set_tests_properties(${name} PROPERTIES ENVIRONMENT "${ARG_ENVIRONMENT}" LABELS unit TIMEOUT ${timeout})
endfunction()

# reachcast_precompile_torch(FIRST target | FROM target [OTHERS target...] [SKIP source...])
#   LibTorch's headers (<torch/torch.h>, <torch/script.h>) precompiled once, in FIRST, and the
#   same precompiled header used by OTHERS (FROM: a header another call made in that target).
#   A translation unit that includes them spends most of its compile time parsing them. Only
#   targets whose flags match its maker's may share it (GCC refuses a header built with other
#   macros, e.g. OpenMP's _REENTRANT, or for other code: an executable's -fPIE against the
#   libraries' -fPIC; then it parses the text again, and -Winvalid-pch says so in the build
#   log). SKIP: sources of these targets (relative to src/, or absolute) that include no
#   LibTorch and compile without the header.
function(reachcast_precompile_torch)
  cmake_parse_arguments(ARG "" "FIRST;FROM" "OTHERS;SKIP" ${ARGN})
  if(ARG_FIRST)
    target_precompile_headers(${ARG_FIRST} PRIVATE <torch/torch.h> <torch/script.h>)
    set(maker ${ARG_FIRST})
  else()
    set(maker ${ARG_FROM})
  endif()
  foreach(t ${ARG_FIRST} ${ARG_OTHERS})
    if(NOT t STREQUAL maker)
      target_precompile_headers(${t} REUSE_FROM ${maker})
    endif()
    target_compile_options(${t} PRIVATE -Winvalid-pch)
  endforeach()
  foreach(s ${ARG_SKIP})
    if(NOT IS_ABSOLUTE "${s}")
      set(s "${PROJECT_SOURCE_DIR}/src/${s}")
    endif()
    set_source_files_properties("${s}" TARGET_DIRECTORY ${ARG_FIRST} ${ARG_OTHERS} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
  endforeach()
endfunction()
