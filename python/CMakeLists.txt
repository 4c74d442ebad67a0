# The Python package `hoplan`: the compiled module _hoplan plus the pure-Python parts,
# laid out under <build>/python/hoplan so that PYTHONPATH=<build>/python imports it.
pybind11_add_module(_hoplan hoplan_module.cpp)
target_link_libraries(_hoplan PRIVATE hoplan_host)
hoplan_set_warnings(_hoplan)
set(HOPLAN_PY_DIR ${CMAKE_BINARY_DIR}/python/hoplan)
set_target_properties(_hoplan PROPERTIES LIBRARY_OUTPUT_DIRECTORY ${HOPLAN_PY_DIR})
set(HOPLAN_PY_FILES __init__.py __init__.pyi nuplan.py py.typed config/hoplan_planner.yaml config/idm_planner_hoplan.yaml
    config/pdm_closed_hoplan.yaml)
foreach(f ${HOPLAN_PY_FILES})
  configure_file(${CMAKE_CURRENT_SOURCE_DIR}/hoplan/${f} ${HOPLAN_PY_DIR}/${f} COPYONLY)
endforeach()
# `cmake --install build/release --component python`: into Debian's python3 site-packages
# (or --prefix elsewhere).
execute_process(COMMAND ${Python3_EXECUTABLE} -c "import sysconfig; print(sysconfig.get_path('platlib', vars={'platbase': ''}).lstrip('/'))"
                OUTPUT_VARIABLE HOPLAN_PY_SITE OUTPUT_STRIP_TRAILING_WHITESPACE)
install(TARGETS _hoplan LIBRARY DESTINATION ${HOPLAN_PY_SITE}/hoplan COMPONENT python)
foreach(f ${HOPLAN_PY_FILES})
  get_filename_component(d ${f} DIRECTORY)
  install(FILES hoplan/${f} DESTINATION ${HOPLAN_PY_SITE}/hoplan/${d} COMPONENT python)
endforeach()
