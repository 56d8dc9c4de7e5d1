# SPDX-License-Identifier: MIT
# The Python package: build/python/tritrace/{__init__.py, _tritrace.*.so}, importable with
# PYTHONPATH=build/python, and installed by `cmake --install` into TT_PYTHON_INSTALL_DIR.
pybind11_add_module(_tritrace MODULE NO_EXTRAS src/module.cpp)
target_link_libraries(_tritrace PRIVATE tritrace tritrace_warnings)
set(tt_py_dir ${PROJECT_BINARY_DIR}/python/tritrace)
set_target_properties(_tritrace PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${tt_py_dir})
configure_file(tritrace/__init__.py ${tt_py_dir}/__init__.py COPYONLY)

set(TT_PYTHON_INSTALL_DIR "" CACHE PATH
    "Where `cmake --install . --component python` puts the tritrace package (empty: the site-packages of Python3_EXECUTABLE)")
set(tt_py_install ${TT_PYTHON_INSTALL_DIR})
if(NOT tt_py_install)
  set(tt_py_install ${Python3_SITEARCH})
endif()
install(TARGETS _tritrace LIBRARY DESTINATION ${tt_py_install}/tritrace COMPONENT python)
install(FILES tritrace/__init__.py DESTINATION ${tt_py_install}/tritrace COMPONENT python)

if(TT_BUILD_TESTS)
  execute_process(COMMAND ${Python3_EXECUTABLE} -c "import pytest" RESULT_VARIABLE tt_no_pytest
                  OUTPUT_QUIET ERROR_QUIET)
  if(tt_no_pytest)
    message(WARNING "pytest is missing for ${Python3_EXECUTABLE}: the Python tests are not run")
  else()
    add_test(NAME python_tests
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python_tests PROPERTIES LABELS quick
      ENVIRONMENT "PYTHONPATH=${PROJECT_BINARY_DIR}/python;TT_SOURCE_DIR=${PROJECT_SOURCE_DIR};TT_CLI=$<TARGET_FILE:tritrace_cli>")
  endif()
endif()
