find_package(GTest REQUIRED)
# nuplan-mini: a nuPlan-format dataset with nuplan-devkit's own scores (see its README).
set(HOPLAN_FIXTURES_DIR "${CMAKE_CURRENT_SOURCE_DIR}/fixtures")
include(GoogleTest)

add_library(hoplan_test_support STATIC support/gl_fixture.cpp)
target_link_libraries(hoplan_test_support PUBLIC hoplan_host GTest::gtest)
target_include_directories(hoplan_test_support PUBLIC ${CMAKE_SOURCE_DIR})

# llvmpipe uses every core by default; CI has two. (One variable only: gtest_discover_tests
# cannot pass a list. Leak suppressions for the GL drivers are compiled into sanitizer
# builds, see host/gl/lsan_suppressions.cpp.)
set(HOPLAN_TEST_ENV "LP_NUM_THREADS=2")

function(hoplan_test name)
  cmake_parse_arguments(ARG "" "LABEL" "SOURCES" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_link_libraries(${name} PRIVATE hoplan_test_support GTest::gtest_main)
  target_compile_definitions(${name} PRIVATE HOPLAN_CLI="$<TARGET_FILE:hoplan>"
                             HOPLAN_FIXTURES="${HOPLAN_FIXTURES_DIR}")
  hoplan_set_warnings(${name})
  add_dependencies(${name} hoplan)
  gtest_discover_tests(${name} PROPERTIES LABELS ${ARG_LABEL} ENVIRONMENT "${HOPLAN_TEST_ENV}"
                       DISCOVERY_TIMEOUT 60)
endfunction()

hoplan_test(test_kernels_raster LABEL kernels SOURCES kernels/test_raster.cpp)
hoplan_test(test_kernels_collision LABEL kernels SOURCES kernels/test_collision_kernels.cpp)
hoplan_test(test_kernels_conv2d LABEL kernels SOURCES kernels/test_conv2d.cpp)
hoplan_test(test_kernels_gemm LABEL kernels SOURCES kernels/test_gemm.cpp)
hoplan_test(test_kernels_parallel LABEL kernels SOURCES kernels/test_parallel.cpp)
hoplan_test(test_kernels_nn_ops LABEL kernels SOURCES kernels/test_nn_ops.cpp)
hoplan_test(test_host_gl LABEL gl SOURCES host/test_gl_runtime.cpp)
hoplan_test(test_host_io LABEL host SOURCES host/test_io.cpp)
hoplan_test(test_host_solver LABEL host SOURCES host/test_solver.cpp)
hoplan_test(test_host_envelope_ldl LABEL host SOURCES host/test_envelope_ldl.cpp)
hoplan_test(test_host_collision_map LABEL host SOURCES host/test_collision_map.cpp)
hoplan_test(test_host_safetensors LABEL host SOURCES host/test_safetensors.cpp)
hoplan_test(test_host_atomic_file LABEL host SOURCES host/test_atomic_file.cpp)
hoplan_test(test_host_resnet_names LABEL host SOURCES host/test_resnet_names.cpp)
hoplan_test(test_host_network_allocations LABEL host SOURCES host/test_network_allocations.cpp support/allocation_counter.cpp)
hoplan_test(test_nuplan_fixture LABEL nuplan SOURCES nuplan/test_fixture_reader.cpp)
hoplan_test(test_nuplan_roundtrip LABEL nuplan SOURCES nuplan/test_roundtrip.cpp)
hoplan_test(test_scene LABEL host SOURCES scene/test_path.cpp scene/test_geometry.cpp scene/test_map.cpp)
hoplan_test(test_synth LABEL synth SOURCES synth/test_synth.cpp)
hoplan_test(test_features LABEL features SOURCES features/test_raster_features.cpp)
hoplan_test(test_training_sample LABEL features SOURCES features/test_training_sample.cpp)
hoplan_test(test_sim_controller LABEL sim SOURCES sim/test_controller.cpp)
hoplan_test(test_metrics LABEL metrics SOURCES metrics/test_metrics.cpp)
hoplan_test(test_sim_runs LABEL sim SOURCES sim/test_simulation.cpp)
hoplan_test(test_hoplan_planner LABEL planners SOURCES planners/test_hoplan_planner.cpp)
hoplan_test(test_speed_choice LABEL planners SOURCES planners/test_speed_choice.cpp)
hoplan_test(test_lane_change_gap LABEL planners SOURCES planners/test_lane_change_gap.cpp)
hoplan_test(test_planner_allocations LABEL planners SOURCES planners/test_planner_allocations.cpp support/allocation_counter.cpp)
hoplan_test(test_idm_planner LABEL planners SOURCES planners/test_idm_planner.cpp)
hoplan_test(test_nn_copy LABEL planners SOURCES planners/test_nn_copy.cpp)
hoplan_test(test_equivalence_raster LABEL equivalence SOURCES equivalence/test_raster_equivalence.cpp)
hoplan_test(test_equivalence_collision LABEL equivalence SOURCES equivalence/test_collision_equivalence.cpp)
hoplan_test(test_equivalence_conv2d LABEL equivalence SOURCES equivalence/test_conv2d_equivalence.cpp)
hoplan_test(test_equivalence_nn_ops LABEL equivalence SOURCES equivalence/test_nn_ops_equivalence.cpp)

# Build-time validation: every real shader with a syntax error appended must be
# rejected by the shader tool with its file and line; good shaders must pass.
add_test(NAME shader_validation_rejects_errors
  COMMAND ${CMAKE_COMMAND} -DTOOL=$<TARGET_FILE:hoplan_shader_tool> -DGLSLANG=${GLSLANG_VALIDATOR}
          -DSHADERS=${CMAKE_SOURCE_DIR}/shaders -DFIXTURES=${CMAKE_CURRENT_SOURCE_DIR}/shader_validation
          -DWORK=${CMAKE_CURRENT_BINARY_DIR}/shader_validation
          -P ${CMAKE_CURRENT_SOURCE_DIR}/shader_validation/check.cmake)
set_tests_properties(shader_validation_rejects_errors PROPERTIES LABELS build)

# The command line, as a user runs it.
add_test(NAME cli_info_opens_a_context COMMAND hoplan info)
add_test(NAME cli_info_json COMMAND hoplan info --json)
add_test(NAME cli_bad_gl_path COMMAND hoplan info --gl glx)
set_tests_properties(cli_bad_gl_path PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli_demo_cpu COMMAND hoplan demo --backend cpu --out ${CMAKE_CURRENT_BINARY_DIR}/demo_cpu.png
         --npy ${CMAKE_CURRENT_BINARY_DIR}/demo_cpu.npy)
add_test(NAME cli_demo_gl COMMAND hoplan demo --backend gl --out ${CMAKE_CURRENT_BINARY_DIR}/demo_gl.png
         --npy ${CMAKE_CURRENT_BINARY_DIR}/demo_gl.npy)
add_test(NAME cli_demo_cpu_equals_gl COMMAND ${CMAKE_COMMAND} -E compare_files
         ${CMAKE_CURRENT_BINARY_DIR}/demo_cpu.npy ${CMAKE_CURRENT_BINARY_DIR}/demo_gl.npy)
set_tests_properties(cli_demo_cpu_equals_gl PROPERTIES DEPENDS "cli_demo_cpu;cli_demo_gl")
set_tests_properties(cli_info_opens_a_context cli_info_json cli_bad_gl_path cli_demo_cpu cli_demo_gl
                     cli_demo_cpu_equals_gl PROPERTIES LABELS cli ENVIRONMENT "${HOPLAN_TEST_ENV}")

# The equivalence suite on each other GL path (the discovered tests above use the
# default, egl-device), and proof that GL tests FAIL when no context opens: OSMesa can
# never satisfy --gl-device gpu, so the suite must exit non-zero, on any machine.
foreach(path egl-surfaceless osmesa)
  add_test(NAME equivalence_raster_on_${path} COMMAND test_equivalence_raster)
  set_tests_properties(equivalence_raster_on_${path} PROPERTIES LABELS equivalence
                       ENVIRONMENT "HOPLAN_GL=${path};LP_NUM_THREADS=2"
                       PASS_REGULAR_EXPRESSION "\\[ GL       \\] ${path}:.*\\[  PASSED  \\]"
                       FAIL_REGULAR_EXPRESSION "FAILED")
endforeach()
add_test(NAME gl_tests_fail_without_context COMMAND test_equivalence_raster)
set_tests_properties(gl_tests_fail_without_context PROPERTIES LABELS gl WILL_FAIL TRUE
                     ENVIRONMENT "HOPLAN_GL=osmesa;HOPLAN_GL_DEVICE=gpu;CI=true")

# The reference check against libtorch (a test dependency only; the runtime never links it).
find_package(Torch QUIET)
if(Torch_FOUND)
  hoplan_test(test_network_libtorch LABEL host SOURCES host/test_network_libtorch.cpp)
  target_link_libraries(test_network_libtorch PRIVATE ${TORCH_LIBRARIES})
  get_target_property(hoplan_torch_inc torch INTERFACE_INCLUDE_DIRECTORIES)
  target_include_directories(test_network_libtorch SYSTEM PRIVATE ${hoplan_torch_inc})
  # The trainer (host/train): model = runtime, losses, cache, resume, data-parallel.
  if(TARGET hoplan_train)
  hoplan_test(test_train_model LABEL train SOURCES train/test_model.cpp)
  target_link_libraries(test_train_model PRIVATE hoplan_train)
  hoplan_test(test_train_loop LABEL train SOURCES train/test_train_loop.cpp)
  target_link_libraries(test_train_loop PRIVATE hoplan_train)
  target_compile_definitions(test_train_loop PRIVATE HOPLAN_TRAIN_CLI="$<TARGET_FILE:hoplan-train>")
  add_dependencies(test_train_loop hoplan-train)
  endif()
else()
  message(WARNING "libtorch (libtorch-dev) not found: the network's libtorch reference test is not built")
endif()
add_test(NAME cli_infer_small_cpu COMMAND hoplan infer --model hoplan-r18-small --random-weights 3 --backend cpu
         --out ${CMAKE_CURRENT_BINARY_DIR}/infer_cpu --repeat 1 --dump --profile)
set_tests_properties(cli_infer_small_cpu PROPERTIES
                     PASS_REGULAR_EXPRESSION "upsample .*neck.full.npy \\[1, 16, 224, 224\\]")
# The GLSL network through the CLI (llvmpipe here): fails, never skips, without GL.
add_test(NAME cli_infer_small_gpu COMMAND hoplan infer --model hoplan-r18-small --random-weights 3 --backend gl
         --out ${CMAKE_CURRENT_BINARY_DIR}/infer_gpu --repeat 1)
set_tests_properties(cli_infer_small_gpu PROPERTIES PASS_REGULAR_EXPRESSION "heatmap.npy \\[1, 16, 448, 448\\]"
                     ENVIRONMENT "${HOPLAN_TEST_ENV}" LABELS cli)
add_test(NAME cli_infer_bad_weights COMMAND hoplan infer --model hoplan-r18-small
         --weights ${CMAKE_SOURCE_DIR}/tests/data/bad_problem.json)
set_tests_properties(cli_infer_bad_weights PROPERTIES PASS_REGULAR_EXPRESSION "bad_problem.json: ")
# The trained model that ships (models/) is the default, on a logged frame of the fixture.
add_test(NAME cli_infer_shipped_model COMMAND hoplan infer --backend cpu --repeat 1 --dataset ${HOPLAN_FIXTURES_DIR}/nuplan-mini
         --scenario 8379549d6d60e288 --iteration 20 --out ${CMAKE_CURRENT_BINARY_DIR}/infer_shipped)
set_tests_properties(cli_infer_shipped_model PROPERTIES
                     PASS_REGULAR_EXPRESSION "weights: .*models/hoplan-r18-small.safetensors.*expert .*plan.png")
add_test(NAME cli_infer_no_shipped_r50 COMMAND hoplan infer --model hoplan-r50 --backend cpu --repeat 1)
set_tests_properties(cli_infer_no_shipped_r50 PROPERTIES PASS_REGULAR_EXPRESSION "no trained hoplan-r50 ships")
set_tests_properties(cli_infer_small_cpu cli_infer_bad_weights cli_infer_shipped_model cli_infer_no_shipped_r50 PROPERTIES LABELS cli)

# The scenario world from the command line: a small suite, listed, rendered; the
# fixture listed as the devkit extracts it.
set(HOPLAN_CLI_SUITE ${CMAKE_CURRENT_BINARY_DIR}/cli_suite)
add_test(NAME cli_synth COMMAND hoplan synth --types starting_left_turn,changing_lane --per-type 2 --seed 3
         --out ${HOPLAN_CLI_SUITE} --overwrite)
add_test(NAME cli_scenarios COMMAND hoplan scenarios ${HOPLAN_CLI_SUITE})
set_tests_properties(cli_scenarios PROPERTIES DEPENDS cli_synth PASS_REGULAR_EXPRESSION "4 logs, 4 scenarios")
add_test(NAME cli_scenarios_fixture COMMAND hoplan scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini)
set_tests_properties(cli_scenarios_fixture PROPERTIES PASS_REGULAR_EXPRESSION "1 logs, 3 scenarios")
add_test(NAME cli_render COMMAND hoplan render ${HOPLAN_CLI_SUITE} --type changing_lane --iteration 30 --expert-future
         --out ${CMAKE_CURRENT_BINARY_DIR}/render_changing_lane.png)
set_tests_properties(cli_render PROPERTIES DEPENDS cli_synth)
add_test(NAME cli_render_fixture_gl COMMAND hoplan render ${HOPLAN_FIXTURES_DIR}/nuplan-mini --index 2 --iteration 0 --backend gl
         --out ${CMAKE_CURRENT_BINARY_DIR}/render_fixture.png)
add_test(NAME cli_render_bad_iteration COMMAND hoplan render ${HOPLAN_FIXTURES_DIR}/nuplan-mini --iteration 151 --out x.png)
set_tests_properties(cli_render_bad_iteration PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli_synth_refuses_existing COMMAND hoplan synth --types changing_lane --out ${HOPLAN_CLI_SUITE})
set_tests_properties(cli_synth_refuses_existing PROPERTIES DEPENDS cli_scenarios WILL_FAIL TRUE)
# The training cache from the command line.
add_test(NAME cli_cache COMMAND hoplan cache ${HOPLAN_CLI_SUITE} --out ${CMAKE_CURRENT_BINARY_DIR}/cli.cache --every 15
         --split val=0.25 --overwrite)
set_tests_properties(cli_cache PROPERTIES DEPENDS cli_synth PASS_REGULAR_EXPRESSION "train \\+ [0-9]+ val frames from 4 scenarios of 4 logs.*KB a frame")
add_test(NAME cli_cache_bad_split COMMAND hoplan cache ${HOPLAN_CLI_SUITE} --out x.cache --split 0.1)
set_tests_properties(cli_cache_bad_split PROPERTIES PASS_REGULAR_EXPRESSION "--split must read val=FRACTION")
set_tests_properties(cli_synth cli_scenarios cli_scenarios_fixture cli_render cli_render_fixture_gl cli_render_bad_iteration
                     cli_synth_refuses_existing cli_cache cli_cache_bad_split PROPERTIES LABELS cli ENVIRONMENT "${HOPLAN_TEST_ENV}")
if(TARGET hoplan-train)
  add_test(NAME cli_train_bad_cache COMMAND hoplan-train ${CMAKE_CURRENT_BINARY_DIR}/no.cache --out ${CMAKE_CURRENT_BINARY_DIR}/no_run)
  set_tests_properties(cli_train_bad_cache PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "hoplan-train: error: .*no.cache: no such training cache")
  add_test(NAME cli_train_runs COMMAND hoplan-train ${CMAKE_CURRENT_BINARY_DIR}/cli.cache --out ${CMAKE_CURRENT_BINARY_DIR}/cli_train
           --batch 2 --max-steps 2 --val-frames 2 --threads 2 --overwrite)
  set_tests_properties(cli_train_runs PROPERTIES LABELS cli DEPENDS cli_cache PASS_REGULAR_EXPRESSION "2 steps; loss .*model.safetensors")
  add_test(NAME cli_train_evaluate COMMAND hoplan-train ${CMAKE_CURRENT_BINARY_DIR}/cli.cache
           --evaluate ${CMAKE_CURRENT_BINARY_DIR}/cli_train/model.safetensors --val-frames 4 --threads 2)
  set_tests_properties(cli_train_evaluate PROPERTIES LABELS cli DEPENDS cli_train_runs
                       PASS_REGULAR_EXPRESSION "on 4 val frames.*heatmap peak within 1 m of the expert at 1 s: [0-9.]+ %")
endif()

# Simulation from the command line: a run on nuplan-mini, resumed, merged, reported.
set(HOPLAN_CLI_RUN ${CMAKE_CURRENT_BINARY_DIR}/cli_run)
add_test(NAME cli_simulate_clean COMMAND ${CMAKE_COMMAND} -E rm -rf ${HOPLAN_CLI_RUN})
add_test(NAME cli_simulate COMMAND hoplan simulate --planner log_replay --challenge all --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini
         --out ${HOPLAN_CLI_RUN} --workers 2)
set_tests_properties(cli_simulate PROPERTIES DEPENDS cli_simulate_clean PASS_REGULAR_EXPRESSION "\\| log_replay \\| 100.00 \\| 99.79 \\| 99.79 \\|")
add_test(NAME cli_simulate_resumes COMMAND hoplan simulate --planner log_replay --challenge all --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini
         --out ${HOPLAN_CLI_RUN})
set_tests_properties(cli_simulate_resumes PROPERTIES DEPENDS cli_simulate PASS_REGULAR_EXPRESSION "9 already done, skipped")
add_test(NAME cli_merge COMMAND hoplan merge ${HOPLAN_CLI_RUN} --out ${CMAKE_CURRENT_BINARY_DIR}/cli_merged)
set_tests_properties(cli_merge PROPERTIES DEPENDS cli_simulate PASS_REGULAR_EXPRESSION "Final score")
add_test(NAME cli_report COMMAND hoplan report ${HOPLAN_CLI_RUN} --playbacks 2)
set_tests_properties(cli_report PROPERTIES DEPENDS cli_simulate PASS_REGULAR_EXPRESSION "report/index.html")
add_test(NAME cli_simulate_bad_planner COMMAND hoplan simulate --planner nope --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini --out x)
set_tests_properties(cli_simulate_bad_planner PROPERTIES WILL_FAIL TRUE)
# Arguments that used to be half-read: each is refused with its name.
add_test(NAME cli_bad_shard COMMAND hoplan simulate --planner idm --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini --out x --shard 1/2/3)
set_tests_properties(cli_bad_shard PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--shard '1/2/3': expected K/N")
add_test(NAME cli_bad_seed COMMAND hoplan synth --seed -1 --out x)
set_tests_properties(cli_bad_seed PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--seed: a seed is a whole number")
add_test(NAME cli_bad_workers COMMAND hoplan simulate --planner idm --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini --out x --workers 0)
set_tests_properties(cli_bad_workers PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--workers: Value 0 not in range 1 to 1024")
# A planner that cannot be built (here its weights file is missing) fails the run before any
# work, named, with every worker's planner made on the worker's thread (no hang, no run.json).
add_test(NAME cli_simulate_unbuildable_planner COMMAND sh -c
         "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/unbuildable'; \
          out=$($<TARGET_FILE:hoplan> simulate --planner hoplan --weights /nonexistent/w.safetensors --workers 2 --challenge cls-nr \
                --scenarios '${HOPLAN_FIXTURES_DIR}/nuplan-mini' --out '${CMAKE_CURRENT_BINARY_DIR}/unbuildable' 2>&1) && exit 1; \
          echo \"$out\"; echo \"$out\" | grep -q 'w.safetensors: cannot open' && test ! -e '${CMAKE_CURRENT_BINARY_DIR}/unbuildable/run.json' \
          && echo 'refused before any work, no run.json'")
set_tests_properties(cli_simulate_unbuildable_planner PROPERTIES LABELS cli TIMEOUT 120
                     PASS_REGULAR_EXPRESSION "refused before any work, no run.json")
# hoplan solve on a shipped example with either linear solver: the same status and objective
# (the envelope LDL^T gives MUMPS' solutions); an unknown solver is refused. With room on the
# clock: the file's 50 ms, a planner step's budget, was too tight for MUMPS' first call on a
# loaded CI host, and a time limit is not what this compares.
add_test(NAME cli_solve_both_linear_solvers COMMAND sh -c
         "a=$($<TARGET_FILE:hoplan> solve --problem '${CMAKE_SOURCE_DIR}/examples/solve/synthetic_0.json' --time-limit 30 | grep -o 'status: .*\\|objective [-0-9.e]*') && \
          b=$($<TARGET_FILE:hoplan> solve --problem '${CMAKE_SOURCE_DIR}/examples/solve/synthetic_0.json' --time-limit 30 --linear-solver mumps | grep -o 'status: .*\\|objective [-0-9.e]*') && \
          echo \"$a\" && echo \"$b\" && test -n \"$a\" && test \"$a\" = \"$b\" && echo 'both linear solvers agree'")
set_tests_properties(cli_solve_both_linear_solvers PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "both linear solvers agree")
add_test(NAME cli_solve_bad_linear_solver COMMAND hoplan solve --problem ${CMAKE_SOURCE_DIR}/examples/solve/synthetic_0.json --linear-solver ma57)
set_tests_properties(cli_solve_bad_linear_solver PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--linear-solver: ma57 not in \\{envelope,mumps\\}")
add_test(NAME cli_solve_bad_time_limit COMMAND hoplan solve --problem ${CMAKE_SOURCE_DIR}/examples/solve/synthetic_0.json --time-limit 0)
set_tests_properties(cli_solve_bad_time_limit PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--time-limit: Value 0 not in range")
add_test(NAME cli_bad_device COMMAND hoplan simulate --planner hoplan --device tpu --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini --out x)
set_tests_properties(cli_bad_device PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--device: tpu not in \\{cpu,gpu\\}")
add_test(NAME cli_device_and_backend COMMAND hoplan simulate --planner hoplan --device gpu --backend cpu --scenarios ${HOPLAN_FIXTURES_DIR}/nuplan-mini --out x)
set_tests_properties(cli_device_and_backend PROPERTIES LABELS cli PASS_REGULAR_EXPRESSION "--backend excludes --device")
# A dataset with one log that is not SQLite: the others are scored, the bad one named, exit 2.
set(HOPLAN_CLI_BADLOG ${CMAKE_CURRENT_BINARY_DIR}/cli_badlog)
add_test(NAME cli_simulate_bad_log COMMAND sh -c
         "rm -rf '${HOPLAN_CLI_BADLOG}' && cp -r '${HOPLAN_FIXTURES_DIR}/nuplan-mini' '${HOPLAN_CLI_BADLOG}' && echo junk > '${HOPLAN_CLI_BADLOG}/data/0000.broken.db' && \
          $<TARGET_FILE:hoplan> simulate --planner log_replay --challenge ols --scenarios '${HOPLAN_CLI_BADLOG}' --out '${HOPLAN_CLI_BADLOG}-run'; \
          code=$?; echo exit=$code; test $code -eq 2")
set_tests_properties(cli_simulate_bad_log PROPERTIES LABELS cli ENVIRONMENT "${HOPLAN_TEST_ENV}"
                     PASS_REGULAR_EXPRESSION "log skipped: .*0000.broken.db.*exit=2")
set_tests_properties(cli_simulate_clean cli_simulate cli_simulate_resumes cli_merge cli_report cli_simulate_bad_planner
                     PROPERTIES LABELS cli ENVIRONMENT "${HOPLAN_TEST_ENV}")

# The Python module (python/): pytest from Debian, against the module built here.
if(TARGET _hoplan)
  add_test(NAME python_bindings COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/python)
  set_tests_properties(python_bindings PROPERTIES LABELS python
    ENVIRONMENT "PYTHONPATH=${CMAKE_BINARY_DIR}/python;HOPLAN_FIXTURES=${HOPLAN_FIXTURES_DIR};OMP_NUM_THREADS=2")
endif()
