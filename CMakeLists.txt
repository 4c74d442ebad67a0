cmake_minimum_required(VERSION 3.25)
project(hoplan VERSION 0.1.0 LANGUAGES CXX)

# hoplan: Imitation with Spatial-Temporal Heatmap as GLSL compute kernels in a
# headless GL context, each with a reference CPU kernel. See docs/kernel-contract.md.

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release)
endif()

option(HOPLAN_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
option(HOPLAN_WERROR "Treat warnings as errors" OFF)
option(HOPLAN_BUILD_TESTS "Build the test suite" ON)
option(HOPLAN_BUILD_BENCH "Build the benchmarks" ON)
option(HOPLAN_FUZZ "Build the libFuzzer targets (clang; with HOPLAN_SANITIZE)" OFF)
option(HOPLAN_PYTHON "Build the Python module (pybind11, Debian's python3)" ON)
if(HOPLAN_PYTHON)
  # The module is a shared object linking the static libraries: they must be PIC.
  set(CMAKE_POSITION_INDEPENDENT_CODE ON)
endif()

list(APPEND CMAKE_MODULE_PATH ${CMAKE_CURRENT_SOURCE_DIR}/cmake)
include(Warnings)
include(Sanitizers)
include(Shaders)

find_package(Threads REQUIRED)
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(PNG REQUIRED)
find_package(CLI11 REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(IPOPT REQUIRED IMPORTED_TARGET ipopt)
# nuPlan data: logs are SQLite, maps are GeoPackage (SQLite) in WGS84 reprojected by PROJ.
find_package(SQLite3 REQUIRED)
find_package(ZLIB REQUIRED)  # the training cache's frame records
pkg_check_modules(PROJ REQUIRED IMPORTED_TARGET proj)
# The GL headers only: libEGL and libOSMesa are opened at run time (dlopen), so one
# binary runs on NVIDIA's EGL, on Mesa, or with only OSMesa, and says which is missing.
find_path(HOPLAN_GL_INCLUDE GL/glcorearb.h REQUIRED)
find_path(HOPLAN_EGL_INCLUDE EGL/egl.h REQUIRED)
find_path(HOPLAN_OSMESA_INCLUDE GL/osmesa.h REQUIRED)

# ---- shaders: embedded into the binary, validated with glslangValidator at build time
add_executable(hoplan_shader_tool tools/shader_tool.cpp)
hoplan_set_warnings(hoplan_shader_tool)
file(GLOB HOPLAN_SHADERS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/*.comp)
file(GLOB HOPLAN_SHADER_INCLUDES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/shaders/common/*.glsl)
hoplan_embed_shaders(hoplan_shaders
  SHADERS ${HOPLAN_SHADERS}
  INCLUDES ${HOPLAN_SHADER_INCLUDES}
  ROOT ${CMAKE_CURRENT_SOURCE_DIR}/shaders)

# ---- kernels/: reference CPU kernels. Pure functions, no GL, no I/O, nothing of ours.
add_library(hoplan_kernels STATIC
  kernels/raster.cpp kernels/detail/raster_prepare.cpp
  kernels/merge_occupancy.cpp
  kernels/place_occupancy.cpp
  kernels/footprint.cpp
  kernels/group_conv.cpp
  kernels/select_points.cpp
  kernels/conv2d.cpp kernels/detail/conv2d_small_groups.cpp kernels/detail/conv2d_pointwise.cpp
  kernels/detail/conv2d_phase_grid.cpp kernels/detail/conv2d_direct.cpp
  kernels/detail/conv2d_winograd.cpp
  kernels/detail/parallel.cpp
  kernels/detail/packed_gemm.cpp
  kernels/detail/gemm.cpp
  kernels/pool2d.cpp
  kernels/upsample2x.cpp
  kernels/linear.cpp
  kernels/concat.cpp
  kernels/activation.cpp)
# Setup's AVX clones must round as the baseline one does (the rasters are the same on every
# machine, and a training cache with them): no fused multiply-adds there. (No errno from
# sqrt either: its square roots are of sums of squares, and they vectorise without it.)
set_source_files_properties(kernels/detail/raster_prepare.cpp PROPERTIES COMPILE_OPTIONS "-ffp-contract=off;-fno-math-errno")
target_include_directories(hoplan_kernels PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(hoplan_kernels PUBLIC Eigen3::Eigen Threads::Threads)
hoplan_set_warnings(hoplan_kernels)

# ---- host/: one library per folder, each linking only the folders below it, so an
# include that reaches up is a link error (docs/conventions.md, "Layers"). From the
# bottom: io, gl, tensor, ops | scene, drive, nuplan, solver | features, collision, nn,
# pictures (host/report's PNG pictures), sim, metrics, synth, train (the cache) |
# planners | eval | report (host/report's HTML report).
set(HOPLAN_INCLUDES ${CMAKE_CURRENT_SOURCE_DIR} ${HOPLAN_GL_INCLUDE} ${HOPLAN_EGL_INCLUDE} ${HOPLAN_OSMESA_INCLUDE})
function(hoplan_library name)
  cmake_parse_arguments(L "" "" "SOURCES;DEPS" ${ARGN})
  add_library(${name} STATIC ${L_SOURCES})
  target_include_directories(${name} PUBLIC ${HOPLAN_INCLUDES})
  target_link_libraries(${name} PUBLIC ${L_DEPS})
  hoplan_set_warnings(${name})
endfunction()

hoplan_library(hoplan_io SOURCES host/io/atomic_file.cpp)
hoplan_library(hoplan_gl SOURCES host/gl/loader.cpp host/gl/context.cpp host/gl/program.cpp host/gl/buffer.cpp host/gl/timer.cpp
  host/gl/runtime.cpp DEPS hoplan_shaders ${CMAKE_DL_LIBS} Threads::Threads)
hoplan_library(hoplan_tensor SOURCES host/tensor/tensor.cpp host/tensor/npy.cpp DEPS hoplan_io hoplan_kernels)
hoplan_library(hoplan_ops SOURCES host/ops/device.cpp host/ops/raster_op.cpp host/ops/collision_ops.cpp host/ops/conv2d_op.cpp
  host/ops/nn_ops.cpp DEPS hoplan_gl hoplan_tensor hoplan_kernels)
hoplan_library(hoplan_scene SOURCES host/scene/geometry.cpp host/scene/map.cpp host/scene/scenario.cpp host/scene/path.cpp
  DEPS hoplan_kernels)
hoplan_library(hoplan_drive SOURCES host/drive/route_path.cpp DEPS hoplan_scene)
hoplan_library(hoplan_nuplan SOURCES host/nuplan/sqlite.cpp host/nuplan/projection.cpp host/nuplan/gpkg_geometry.cpp host/nuplan/map_read.cpp host/nuplan/map_write.cpp host/nuplan/log_io.cpp host/nuplan/scenarios.cpp
  DEPS hoplan_scene hoplan_io SQLite::SQLite3 PkgConfig::PROJ nlohmann_json::nlohmann_json)
hoplan_library(hoplan_solver SOURCES host/solver/post_solver.cpp host/solver/problem_json.cpp host/solver/envelope_ldl.cpp host/solver/ma27_shim.cpp
  DEPS hoplan_io PkgConfig::IPOPT Eigen3::Eigen nlohmann_json::nlohmann_json)
hoplan_library(hoplan_features SOURCES host/features/demo_scene.cpp host/features/raster_features.cpp host/features/training_sample.cpp
  DEPS hoplan_ops hoplan_scene hoplan_solver hoplan_tensor)
hoplan_library(hoplan_collision SOURCES host/collision/collision_map.cpp DEPS hoplan_ops hoplan_scene hoplan_solver)
hoplan_library(hoplan_nn SOURCES host/nn/safetensors.cpp host/nn/resnet.cpp host/nn/network.cpp DEPS hoplan_io hoplan_ops)
# The trained models that ship with the source (models/<preset>.safetensors).
target_compile_definitions(hoplan_nn PRIVATE HOPLAN_MODELS_DIR="${CMAKE_CURRENT_SOURCE_DIR}/models")
hoplan_library(hoplan_pictures SOURCES host/report/png.cpp host/report/raster_image.cpp host/report/plan_picture.cpp
  host/report/solver_picture.cpp host/report/planner_picture.cpp
  DEPS hoplan_features hoplan_io hoplan_nuplan hoplan_scene hoplan_solver hoplan_tensor PNG::PNG)
hoplan_library(hoplan_sim SOURCES host/sim/trajectory.cpp host/sim/controller.cpp host/sim/simulation.cpp host/sim/idm_agents.cpp
  DEPS hoplan_drive hoplan_scene)
hoplan_library(hoplan_metrics SOURCES host/metrics/savgol.cpp host/metrics/route.cpp host/metrics/metrics.cpp host/metrics/open_loop.cpp
  DEPS hoplan_scene hoplan_sim)
hoplan_library(hoplan_synth SOURCES host/synth/town.cpp host/synth/world.cpp host/synth/scenario_types.cpp host/synth/suite.cpp
  host/synth/stats.cpp host/synth/expert_check.cpp DEPS hoplan_nuplan hoplan_scene Threads::Threads)
hoplan_library(hoplan_train_cache SOURCES host/train/cache.cpp DEPS hoplan_features hoplan_nuplan ZLIB::ZLIB)
hoplan_library(hoplan_planners SOURCES host/planners/log_replay.cpp host/planners/idm_planner.cpp host/planners/pdm_closed.cpp
  host/planners/hoplan_planner.cpp host/planners/speed_choice.cpp host/planners/lane_change_gap.cpp host/planners/nn_copy.cpp host/planners/registry.cpp
  DEPS hoplan_collision hoplan_drive hoplan_features hoplan_metrics hoplan_nn hoplan_ops hoplan_pictures hoplan_scene hoplan_sim hoplan_solver
  hoplan_train_cache)
hoplan_library(hoplan_eval SOURCES host/eval/runner.cpp host/eval/synthetic_problems.cpp
  DEPS hoplan_collision hoplan_io hoplan_metrics hoplan_nuplan hoplan_planners hoplan_sim)
hoplan_library(hoplan_report SOURCES host/report/html_report.cpp
  DEPS hoplan_eval hoplan_features hoplan_io hoplan_nuplan hoplan_pictures hoplan_scene hoplan_solver hoplan_tensor PNG::PNG)

# Everything of host/, for the executables, tests and benchmarks.
add_library(hoplan_host INTERFACE)
target_link_libraries(hoplan_host INTERFACE hoplan_report hoplan_eval hoplan_planners hoplan_train_cache hoplan_synth hoplan_metrics
  hoplan_sim hoplan_pictures hoplan_nn hoplan_collision hoplan_features hoplan_solver hoplan_nuplan hoplan_drive hoplan_scene
  hoplan_ops hoplan_tensor hoplan_gl hoplan_io hoplan_kernels hoplan_shaders)
if(HOPLAN_SANITIZE)
  # Linked as an object so every executable gets the driver leak suppressions.
  add_library(hoplan_lsan_suppressions OBJECT host/gl/lsan_suppressions.cpp)
  target_include_directories(hoplan_lsan_suppressions PRIVATE ${HOPLAN_INCLUDES})
  target_link_libraries(hoplan_host INTERFACE $<TARGET_OBJECTS:hoplan_lsan_suppressions>)
endif()

# The subcommands as a library: the hoplan executable and the CLI's fuzz target share them.
add_library(hoplan_cli STATIC host/cli/commands.cpp host/cli/cmd_info.cpp host/cli/cmd_demo.cpp host/cli/cmd_solve.cpp
  host/cli/cmd_infer.cpp host/cli/cmd_plan.cpp host/cli/cmd_synth.cpp host/cli/cmd_scenarios.cpp host/cli/cmd_render.cpp
  host/cli/cmd_simulate.cpp host/cli/cmd_merge.cpp host/cli/cmd_report.cpp host/cli/cmd_cache.cpp)
target_link_libraries(hoplan_cli PUBLIC hoplan_host CLI11::CLI11 nlohmann_json::nlohmann_json)
hoplan_set_warnings(hoplan_cli)
add_executable(hoplan host/cli/main.cpp)
target_link_libraries(hoplan PRIVATE hoplan_cli)
hoplan_set_warnings(hoplan)

# ---- host/train/: the libtorch trainer and hoplan-train (only the trainer links libtorch)
if(NOT HOPLAN_FUZZ)  # the fuzz build (clang) needs no trainer
  find_package(Torch QUIET)
endif()
# The data-parallel trainer includes c10d's Gloo headers (Debian: libgloo-dev).
find_path(HOPLAN_GLOO_INCLUDE gloo/algorithm.h)
if(HOPLAN_FUZZ)
  # no trainer in the fuzz build
elseif(Torch_FOUND AND NOT HOPLAN_GLOO_INCLUDE)
  message(WARNING "libtorch found but not Gloo's headers (libgloo-dev): hoplan-train and the training tests are not built")
elseif(Torch_FOUND)
  add_library(hoplan_train STATIC host/train/model.cpp host/train/loader.cpp host/train/trainer.cpp host/train/curves.cpp)
  target_link_libraries(hoplan_train PUBLIC hoplan_host ${TORCH_LIBRARIES})
  get_target_property(hoplan_torch_includes torch INTERFACE_INCLUDE_DIRECTORIES)
  # Torch's headers are not -Wshadow/-Wconversion clean: treat them as system headers.
  target_include_directories(hoplan_train SYSTEM PUBLIC ${hoplan_torch_includes})
  hoplan_set_warnings(hoplan_train)
  add_executable(hoplan-train host/cli/train_main.cpp)
  target_link_libraries(hoplan-train PRIVATE hoplan_train CLI11::CLI11)
  hoplan_set_warnings(hoplan-train)
else()
  message(WARNING "libtorch (libtorch-dev) not found: hoplan-train and the training tests are not built")
endif()

if(HOPLAN_PYTHON)
  # Debian's interpreter (where python3-numpy and python3-pytest live), not one earlier on
  # PATH, unless told otherwise.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3)
  endif()
  find_package(Python3 COMPONENTS Interpreter Development.Module)
  find_package(pybind11 CONFIG)
  if(Python3_FOUND AND pybind11_FOUND)
    add_subdirectory(python)
  else()
    message(WARNING "pybind11 (pybind11-dev) or python3-dev not found: the Python module is not built")
  endif()
endif()

if(HOPLAN_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(HOPLAN_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
if(HOPLAN_BUILD_BENCH)
  add_subdirectory(bench)
endif()
