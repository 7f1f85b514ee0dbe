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

set(_py_sources __init__.py dataset.py run.py recording.py torch.py py.typed _reachcast.pyi)
set(_py_outputs)
foreach(f ${_py_sources})
  add_custom_command(OUTPUT ${REACHCAST_PYTHON_DIR}/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/reachcast/${f} ${REACHCAST_PYTHON_DIR}/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/reachcast/${f})
  list(APPEND _py_outputs ${REACHCAST_PYTHON_DIR}/${f})
  install(FILES reachcast/${f} DESTINATION lib/python3/dist-packages/reachcast COMPONENT Runtime)
endforeach()
add_custom_target(reachcast_python ALL DEPENDS ${_py_outputs} _reachcast)

# The wheel: pyproject.toml and setup.py beside the package in build/python, built by
# Debian's pip and setuptools without build isolation or an index (nothing downloads) into
# build/python/dist; `pip install build/python/dist/reachcast-*.whl` in a venv made with
# --system-site-packages (numpy and pandas from Debian).
configure_file(pyproject.toml.in ${PROJECT_BINARY_DIR}/python/pyproject.toml @ONLY)
configure_file(setup.py ${PROJECT_BINARY_DIR}/python/setup.py COPYONLY)
set(REACHCAST_WHEEL_STAMP ${PROJECT_BINARY_DIR}/python/dist/.built)
add_custom_command(OUTPUT ${REACHCAST_WHEEL_STAMP}
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${PROJECT_BINARY_DIR}/python/dist ${PROJECT_BINARY_DIR}/python/build
          ${PROJECT_BINARY_DIR}/python/reachcast.egg-info
  COMMAND ${CMAKE_COMMAND} -E env PIP_NO_INDEX=1 PIP_DISABLE_PIP_VERSION_CHECK=1 PIP_ROOT_USER_ACTION=ignore
          ${Python3_EXECUTABLE} -m pip wheel --no-build-isolation --no-deps --no-index -q -w dist .
  COMMAND ${CMAKE_COMMAND} -E rm -rf ${PROJECT_BINARY_DIR}/python/build ${PROJECT_BINARY_DIR}/python/reachcast.egg-info
  COMMAND ${CMAKE_COMMAND} -E touch ${REACHCAST_WHEEL_STAMP}
  WORKING_DIRECTORY ${PROJECT_BINARY_DIR}/python
  DEPENDS ${_py_outputs} _reachcast ${PROJECT_BINARY_DIR}/python/pyproject.toml ${PROJECT_BINARY_DIR}/python/setup.py
  COMMENT "Python wheel: build/python/dist/reachcast-${PROJECT_VERSION}-*.whl"
  VERBATIM)
add_custom_target(reachcast_wheel ALL DEPENDS ${REACHCAST_WHEEL_STAMP})
install(TARGETS _reachcast LIBRARY DESTINATION lib/python3/dist-packages/reachcast COMPONENT Runtime)
install(FILES examples/analyse_run.py DESTINATION ${CMAKE_INSTALL_DOCDIR}/examples COMPONENT Runtime)

if(REACHCAST_BUILD_TESTS)
  # Debian's python3 and pytest, on the package as built; the test drives the executables.
  add_test(NAME Python.Package COMMAND /usr/bin/python3 -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
  set_tests_properties(Python.Package PROPERTIES LABELS slow TIMEOUT 600
    ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;REACHCAST_BIN=${PROJECT_BINARY_DIR}/bin;MPLBACKEND=Agg;REACHCAST_WHEELS=${PROJECT_BINARY_DIR}/python/dist")
endif()
