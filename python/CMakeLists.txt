# The Python package `reachcast` (docs/python.md): pure-Python readers of datasets and runs
# (numpy memory maps, pandas), and the C++ streaming predictor and recording reader through
# pybind11 (module.cpp -> reachcast/_reachcast*.so). Built into build/python/reachcast
# (PYTHONPATH=build/python), installed into lib/python3/dist-packages for Debian's python3.
find_package(Python3 REQUIRED COMPONENTS Interpreter Development.Module)
find_package(pybind11 CONFIG REQUIRED)
set(REACHCAST_PYTHON_DIR ${PROJECT_BINARY_DIR}/python/reachcast)
pybind11_add_module(_reachcast MODULE module.cpp)
target_link_libraries(_reachcast PRIVATE reachcast_realtime reachcast_model reachcast_io reachcast_core)
target_compile_options(_reachcast PRIVATE -Wall -Wextra -Wno-unused-parameter)
set_target_properties(_reachcast PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${REACHCAST_PYTHON_DIR})

set(_py_sources __init__.py dataset.py run.py recording.py)
set(_py_outputs)
foreach(f ${_py_sources})
  add_custom_command(OUTPUT ${REACHCAST_PYTHON_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/reachcast/${f} ${REACHCAST_PYTHON_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reachcast/${f})
  list(APPEND _py_outputs ${REACHCAST_PYTHON_DIR}/${f})
  install(FILES reachcast/${f} DESTINATION lib/python3/dist-packages/reachcast COMPONENT Runtime)
endforeach()
add_custom_target(reachcast_python ALL DEPENDS ${_py_outputs} _reachcast)
install(TARGETS _reachcast LIBRARY DESTINATION lib/python3/dist-packages/reachcast COMPONENT Runtime)
install(FILES examples/analyse_run.py DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples COMPONENT Runtime)

if(REACHCAST_BUILD_TESTS)
  # Debian's python3 and pytest, on the package as built; the test drives the executables.
  add_test(NAME Python.Package COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(Python.Package PROPERTIES LABELS slow TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;REACHCAST_BIN=${PROJECT_BINARY_DIR}/bin;MPLBACKEND=Agg")
endif()
